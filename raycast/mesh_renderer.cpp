#include "raycast/mesh_renderer.h"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace vantage {
namespace {

// libOSMesa (and through it LLVM's llvmpipe, ~50 MB resident once its relocations are done) is
// loaded when the first renderer is made, not linked: commands that never draw a mesh do not
// pay for it. These pointers, resolved from the library by LoadOsMesa, shadow the GL headers'
// prototypes inside namespace vantage, so the calls below read as plain GL.
#define VANTAGE_OSMESA_ENTRY_POINTS(X) \
    X(OSMesaCreateContextAttribs)      \
    X(OSMesaMakeCurrent)               \
    X(OSMesaDestroyContext)            \
    X(glAttachShader)                  \
    X(glBindBuffer)                    \
    X(glBindFramebuffer)               \
    X(glBindRenderbuffer)              \
    X(glBindVertexArray)               \
    X(glBufferData)                    \
    X(glCheckFramebufferStatus)        \
    X(glClearBufferfv)                 \
    X(glCompileShader)                 \
    X(glCreateProgram)                 \
    X(glCreateShader)                  \
    X(glDeleteFramebuffers)            \
    X(glDeleteRenderbuffers)           \
    X(glDeleteShader)                  \
    X(glDepthFunc)                     \
    X(glDisable)                       \
    X(glDrawBuffers)                   \
    X(glDrawElements)                  \
    X(glEnable)                        \
    X(glEnableVertexAttribArray)       \
    X(glFramebufferRenderbuffer)       \
    X(glGenBuffers)                    \
    X(glGenFramebuffers)               \
    X(glGenRenderbuffers)              \
    X(glGenVertexArrays)               \
    X(glGetError)                      \
    X(glGetIntegerv)                   \
    X(glGetProgramiv)                  \
    X(glGetShaderInfoLog)              \
    X(glGetShaderiv)                   \
    X(glGetString)                     \
    X(glGetUniformLocation)            \
    X(glLinkProgram)                   \
    X(glPixelStorei)                   \
    X(glReadBuffer)                    \
    X(glReadPixels)                    \
    X(glRenderbufferStorage)           \
    X(glShaderSource)                  \
    X(glUniformMatrix4fv)              \
    X(glUseProgram)                    \
    X(glVertexAttribPointer)           \
    X(glViewport)

#define VANTAGE_DECLARE_ENTRY_POINT(name) decltype(&::name) name = nullptr;
VANTAGE_OSMESA_ENTRY_POINTS(VANTAGE_DECLARE_ENTRY_POINT)
#undef VANTAGE_DECLARE_ENTRY_POINT

/// Opens libOSMesa once per process (never closed) and resolves every entry point.
/// @throws vantage::Error naming the library or the missing symbol.
void LoadOsMesa() {
    static std::once_flag once;
    std::call_once(once, [] {
        void* lib = nullptr;
        std::string tried;
        for (const char* path : {"libOSMesa.so.8", VANTAGE_OSMESA_LIBRARY}) {
            lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
            if (lib != nullptr) break;
            const char* why = dlerror();
            tried += std::string(tried.empty() ? "" : "; ") + (why ? why : path);
        }
        if (lib == nullptr) {
            throw Error("mesh renderer: cannot load libOSMesa (Debian package libosmesa6): " +
                        tried);
        }
#define VANTAGE_RESOLVE_ENTRY_POINT(name)                       \
    name = reinterpret_cast<decltype(name)>(dlsym(lib, #name)); \
    if (name == nullptr) throw Error("mesh renderer: libOSMesa has no " + std::string(#name));
        VANTAGE_OSMESA_ENTRY_POINTS(VANTAGE_RESOLVE_ENTRY_POINT)
#undef VANTAGE_RESOLVE_ENTRY_POINT
    });
}

const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 color;
uniform mat4 cam_from_mesh;
uniform mat4 projection;
out float z_cam;
out vec3 v_color;
void main() {
    vec4 p = cam_from_mesh * vec4(position, 1.0);
    z_cam = p.z;
    v_color = color;
    gl_Position = projection * p;
}
)";

const char* kFragmentShader = R"(#version 330 core
in float z_cam;
in vec3 v_color;
layout(location = 0) out float out_depth;
layout(location = 1) out vec4 out_color;
void main() {
    out_depth = 1.0 / gl_FragCoord.w;  // w_clip = z: exact up to rounding, unlike a varying
    out_color = vec4(v_color, 1.0);
}
)";

GLuint Compile(GLenum type, const char* source) {
    const GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &source, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[2048] = {0};
        glGetShaderInfoLog(s, sizeof(log) - 1, nullptr, log);
        throw Error(std::string("mesh renderer: shader does not compile: ") + log);
    }
    return s;
}

}  // namespace

Eigen::Matrix4f GlProjectionFromIntrinsics(const PinholeIntrinsics& K, float near_m, float far_m) {
    K.Validate();
    VANTAGE_CHECK_ARG(std::isfinite(near_m) && std::isfinite(far_m) && near_m > 0 && far_m > near_m,
                      "GL projection depth range [" << near_m << ", " << far_m << "]");
    const double w = K.width, h = K.height, n = near_m, f = far_m;
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    // x_ndc = 2 (u + 0.5) / W - 1 with u = fx x / z + cx, and likewise for y (image rows up).
    P(0, 0) = 2.0 * K.fx / w;
    P(0, 2) = 2.0 * (K.cx + 0.5) / w - 1.0;
    P(1, 1) = 2.0 * K.fy / h;
    P(1, 2) = 2.0 * (K.cy + 0.5) / h - 1.0;
    P(2, 2) = (f + n) / (f - n);
    P(2, 3) = -2.0 * f * n / (f - n);
    P(3, 2) = 1.0;
    return P.cast<float>();
}

void MeshRenderOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(near_m) && near_m > 0,
                      "MeshRenderOptions::near_m = " << near_m);
    VANTAGE_CHECK_ARG(std::isfinite(far_m) && far_m > near_m,
                      "MeshRenderOptions::far_m = " << far_m << " (must exceed near_m)");
}

struct MeshRenderer::Impl {
    OSMesaContext ctx = nullptr;
    std::vector<unsigned char> default_buffer = std::vector<unsigned char>(4 * 4 * 4);
    GLuint program = 0, vao = 0, vbo_pos = 0, vbo_col = 0, ebo = 0;
    GLuint fbo = 0, rb_depth_value = 0, rb_color = 0, rb_zbuffer = 0;
    int fb_width = 0, fb_height = 0;
    GLsizei index_count = 0;
    Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();

    void MakeCurrent() {
        if (!OSMesaMakeCurrent(ctx, default_buffer.data(), GL_UNSIGNED_BYTE, 4, 4)) {
            throw Error("mesh renderer: OSMesaMakeCurrent failed");
        }
    }

    void EnsureFramebuffer(int width, int height) {
        if (width == fb_width && height == fb_height) return;
        if (fbo != 0) {
            glDeleteFramebuffers(1, &fbo);
            const GLuint rbs[3] = {rb_depth_value, rb_color, rb_zbuffer};
            glDeleteRenderbuffers(3, rbs);
        }
        GLint max_size = 0;
        glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
        VANTAGE_CHECK_ARG(width <= max_size && height <= max_size,
                          "mesh renderer: " << width << "x" << height << " exceeds GL's "
                                            << max_size << " pixels");
        glGenFramebuffers(1, &fbo);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        GLuint rbs[3];
        glGenRenderbuffers(3, rbs);
        rb_depth_value = rbs[0];
        rb_color = rbs[1];
        rb_zbuffer = rbs[2];
        glBindRenderbuffer(GL_RENDERBUFFER, rb_depth_value);
        glRenderbufferStorage(GL_RENDERBUFFER, GL_R32F, width, height);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER,
                                  rb_depth_value);
        glBindRenderbuffer(GL_RENDERBUFFER, rb_color);
        glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_RENDERBUFFER, rb_color);
        glBindRenderbuffer(GL_RENDERBUFFER, rb_zbuffer);
        glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, width, height);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_zbuffer);
        if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
            throw Error("mesh renderer: framebuffer incomplete");
        }
        fb_width = width;
        fb_height = height;
    }
};

MeshRenderer::MeshRenderer() : impl_(std::make_unique<Impl>()) {
    LoadOsMesa();
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           24,
                           OSMESA_PROFILE,
                           OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
    impl_->ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    if (impl_->ctx == nullptr)
        throw Error("mesh renderer: OSMesa cannot create a GL 3.3 core context");
    impl_->MakeCurrent();
    const GLuint vs = Compile(GL_VERTEX_SHADER, kVertexShader);
    const GLuint fs = Compile(GL_FRAGMENT_SHADER, kFragmentShader);
    impl_->program = glCreateProgram();
    glAttachShader(impl_->program, vs);
    glAttachShader(impl_->program, fs);
    glLinkProgram(impl_->program);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(impl_->program, GL_LINK_STATUS, &ok);
    if (!ok) throw Error("mesh renderer: shader program does not link");
    glGenVertexArrays(1, &impl_->vao);
    GLuint buffers[3];
    glGenBuffers(3, buffers);
    impl_->vbo_pos = buffers[0];
    impl_->vbo_col = buffers[1];
    impl_->ebo = buffers[2];
}

MeshRenderer::~MeshRenderer() {
    if (impl_ && impl_->ctx) OSMesaDestroyContext(impl_->ctx);
}

std::string MeshRenderer::RendererName() const {
    impl_->MakeCurrent();
    const GLubyte* s = glGetString(GL_RENDERER);
    return s ? reinterpret_cast<const char*>(s) : "";
}

void MeshRenderer::SetMesh(const TriangleMesh& mesh) {
    const std::size_t nv = mesh.vertices.size();
    for (const auto& t : mesh.triangles) {
        VANTAGE_CHECK_ARG(
            t.minCoeff() >= 0 && static_cast<std::size_t>(t.maxCoeff()) < nv,
            "mesh triangle (" << t.transpose() << ") indexes past " << nv << " vertices");
    }
    impl_->MakeCurrent();
    impl_->origin_m = mesh.origin_m;
    glBindVertexArray(impl_->vao);
    glBindBuffer(GL_ARRAY_BUFFER, impl_->vbo_pos);
    glBufferData(GL_ARRAY_BUFFER, nv * sizeof(Eigen::Vector3f), mesh.vertices.data(),
                 GL_STATIC_DRAW);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Eigen::Vector3f), nullptr);
    glEnableVertexAttribArray(0);
    std::vector<std::uint8_t> rgb(3 * nv, 160);  // grey without vertex colours
    if (mesh.colors.size() == nv) {
        for (std::size_t i = 0; i < nv; ++i) {
            for (int c = 0; c < 3; ++c) rgb[3 * i + c] = mesh.colors[i][c];
        }
    }
    glBindBuffer(GL_ARRAY_BUFFER, impl_->vbo_col);
    glBufferData(GL_ARRAY_BUFFER, rgb.size(), rgb.data(), GL_STATIC_DRAW);
    glVertexAttribPointer(1, 3, GL_UNSIGNED_BYTE, GL_TRUE, 3, nullptr);
    glEnableVertexAttribArray(1);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, impl_->ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, mesh.triangles.size() * sizeof(Eigen::Vector3i),
                 mesh.triangles.data(), GL_STATIC_DRAW);
    impl_->index_count = static_cast<GLsizei>(3 * mesh.triangles.size());
    glBindVertexArray(0);
}

MeshRenderImage MeshRenderer::Render(const PinholeIntrinsics& K,
                                     const Pose& world_from_cam,
                                     const MeshRenderOptions& options) {
    const auto t0 = std::chrono::steady_clock::now();
    K.Validate();
    ValidatePose(world_from_cam, "mesh render world_from_cam");
    options.Validate();
    Impl& m = *impl_;
    m.MakeCurrent();
    m.EnsureFramebuffer(K.width, K.height);

    // cam_from_mesh in double: the mesh origin and the camera may both be far from the world's.
    Pose world_from_mesh = Pose::Identity();
    world_from_mesh.translation() = m.origin_m;
    const Eigen::Matrix4f cam_from_mesh =
        (world_from_cam.inverse() * world_from_mesh).matrix().cast<float>();
    const Eigen::Matrix4f P = GlProjectionFromIntrinsics(K, options.near_m, options.far_m);

    glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
    const GLenum draw[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, draw);
    glViewport(0, 0, K.width, K.height);
    glDisable(GL_CULL_FACE);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    const GLfloat zero[4] = {0, 0, 0, 0};
    const GLfloat one = 1.f;
    glClearBufferfv(GL_COLOR, 0, zero);
    glClearBufferfv(GL_COLOR, 1, zero);
    glClearBufferfv(GL_DEPTH, 0, &one);
    if (m.index_count > 0) {
        glUseProgram(m.program);
        glUniformMatrix4fv(glGetUniformLocation(m.program, "cam_from_mesh"), 1, GL_FALSE,
                           cam_from_mesh.data());
        glUniformMatrix4fv(glGetUniformLocation(m.program, "projection"), 1, GL_FALSE, P.data());
        glBindVertexArray(m.vao);
        glDrawElements(GL_TRIANGLES, m.index_count, GL_UNSIGNED_INT, nullptr);
        glBindVertexArray(0);
    }

    MeshRenderImage out;
    out.depth = DepthImage(K.height, K.width);
    glPixelStorei(GL_PACK_ALIGNMENT, 4);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, K.width, K.height, GL_RED, GL_FLOAT, out.depth.data);
    if (options.color) {
        cv::Mat rgba(K.height, K.width, CV_8UC4);
        glReadBuffer(GL_COLOR_ATTACHMENT1);
        glReadPixels(0, 0, K.width, K.height, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data);
        cv::cvtColor(rgba, out.color, cv::COLOR_RGBA2BGR);
    }
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR) throw Error("mesh renderer: GL error " + std::to_string(err));
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

}  // namespace vantage
