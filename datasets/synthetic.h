#pragma once
/// @file
/// vantage's built-in synthetic scene: the project's default data, with exact ground truth.
///
/// A furnished room made of analytic primitives (boxes, spheres, capped cylinders, finite
/// rectangles), a smooth hand-held-like camera path, an exact CPU ray caster, a Kinect-like depth
/// sensor model and a writer that produces a TUM RGB-D folder with ground-truth depth, poses and
/// mesh. Everything is a deterministic function of a 64-bit seed and does not depend on the
/// number of threads.
///
/// World frame: metres, y UP (gravity along -y), floor at y = 0. The default room spans
/// x in [-2.2, 2.2], y in [0, 2.8], z in [-2.2, 2.2]. Camera frames are OpenCV style (x right,
/// y down, z forward); poses are world_from_cam.

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "datasets/types.h"

namespace vantage {

/// Time origin of the camera path and base epoch of written sequences: 1,000,000,000 s, in ns.
/// Colour frame 0 of a written sequence is captured at exactly this timestamp.
constexpr Timestamp kSynthEpochNs = 1'000'000'000LL * kNanosPerSecond;

/// Depth-sensor model (structured light, Kinect v1 like). Applied per pixel of an exact
/// ground-truth render, in this order (the first rule that drops a pixel wins):
///   1. disabled: measured = GT, bit for bit (no other rule applies);
///   2. GT miss (0) or IR-absorbing object: 0;
///   3. grazing angle: theta = angle between the surface normal and the ray back to the camera;
///      dropped with probability p(theta) = clamp((theta - (grazing_angle_deg - grazing_ramp_deg))
///      / grazing_ramp_deg, 0, 1), i.e. 0 below the ramp, linear inside it, 1 at and beyond
///      grazing_angle_deg (a step at grazing_angle_deg when the ramp is 0);
///   4. depth edge: a pixel with a 4-neighbour whose GT depth is 0 or differs by more than
///      edge_jump_m (both sides of the jump) is dropped with probability edge_dropout_prob;
///   5. axial noise: z' = z + sigma(z) * n, n ~ N(0, 1), sigma(z) = noise_sigma0_m +
///      noise_sigma2 * (z - noise_z0_m)^2 (Nguyen, Izadi, Lovell 2012, Kinect v1);
///   6. disparity quantization (disparity_step_px > 0): d = f_q * baseline_m / z' with
///      f_q = quantization_focal_px (or fx when 0),
///      d_q = round(d / disparity_step_px) * disparity_step_px, z'' = f_q * baseline_m / d_q,
///      with fx of the rendered intrinsics: a downscaled camera quantizes more coarsely, as a
///      low-resolution sensor would (at 640 x 480 the depth step is ~2.6 cm at 3 m);
///   7. range: z'' outside [min_depth_m, max_depth_m] becomes 0.
/// Random numbers come from a counter-based hash of (scene seed, frame seed, pixel, stream), so
/// results are independent of thread count and scheduling.
struct SensorModelOptions {
    bool enabled = true;               // false: measured depth = GT depth exactly
    float min_depth_m = 0.5f;          // shortest measurable depth, m, > 0
    float max_depth_m = 4.0f;          // longest measurable depth, m, > min_depth_m
    float noise_sigma0_m = 0.0012f;    // constant axial noise, m, >= 0
    float noise_sigma2 = 0.0019f;      // quadratic axial noise coefficient, 1/m, >= 0
    float noise_z0_m = 0.4f;           // depth of minimal noise, m, finite
    float disparity_step_px = 0.125f;  // disparity quantization step, px, >= 0 (0 = off)
    float baseline_m = 0.075f;         // projector-camera baseline for quantization, m, > 0
    float quantization_focal_px = 580.f;  // focal length of the sensor's native disparity grid
                                          // (Kinect v1 IR camera at 640 px), px, >= 0; 0 = the
                                          // rendered camera's fx. A fixed native focal keeps
                                          // the depth steps of a real sensor at any image size.
    float grazing_angle_deg = 75.f;    // incidence angle from which every pixel drops, deg,
                                       // in (0, 90]
    float grazing_ramp_deg = 10.f;     // width of the linear dropout ramp below it, deg,
                                       // in [0, grazing_angle_deg]
    float edge_dropout_prob = 0.5f;    // dropout probability next to a depth jump, [0, 1]
    float edge_jump_m = 0.05f;         // GT depth difference that makes a jump, m, > 0

    /// Axial noise standard deviation at depth z_m (rule 5), metres.
    float NoiseSigma(float z_m) const {
        const float dz = z_m - noise_z0_m;
        return noise_sigma0_m + noise_sigma2 * dz * dz;
    }
    /// Dropout probability at incidence angle theta_deg (rule 3), in [0, 1].
    float GrazingDropoutProbability(float theta_deg) const;

    /// @throws vantage::InvalidArgument naming the first field that violates its range.
    void Validate() const;
};

/// Shape of an analytic primitive. Each shape lives in its own local frame (world_from_local).
enum class SynthShape {
    kBox,       // solid box centred at the origin, half extents size_m
    kSphere,    // solid sphere centred at the origin, radius size_m.x()
    kCylinder,  // solid capped cylinder, axis local z, radius size_m.x(),
                // z in [-size_m.z(), size_m.z()]
    kRectangle  // two-sided zero-thickness rectangle in the local z = 0 plane,
                // |x| <= size_m.x(), |y| <= size_m.y()
};

/// Procedural colour pattern, evaluated in 2D surface coordinates (s, t) in metres: rectangle
/// and box faces use their in-plane local coordinates, spheres arc lengths along longitude and
/// latitude, cylinders arc length around the axis and the axial coordinate (caps: local x, y).
enum class SynthPattern {
    kPlain,      // base colour only
    kChecker,    // squares of side period_m alternating base / alt
    kStripes,    // bands of width period_m along s alternating base / alt
    kValueNoise  // smooth two-octave value noise of feature size period_m blending base / alt
};

/// Surface appearance. Every pattern also carries a fine +-5 % value-noise grain (period / 4)
/// so that no surface is perfectly uniform.
struct SynthMaterial {
    Eigen::Vector3d base_rgb{0.6, 0.6, 0.6};  // albedo, RGB in [0, 1]
    Eigen::Vector3d alt_rgb{0.4, 0.4, 0.4};   // second pattern albedo, RGB in [0, 1]
    SynthPattern pattern = SynthPattern::kPlain;
    double period_m = 0.2;  // pattern period in surface coordinates, m, > 0
};

/// One analytic primitive of the scene. A primitive may move once, instantaneously: it is at
/// world_from_local for t < moved_at_ns and at *world_from_local_after from t = moved_at_ns on
/// (see WorldFromLocalAt). Its texture moves with it (patterns live in local coordinates).
struct SynthPrimitive {
    SynthShape shape = SynthShape::kBox;
    Pose world_from_local = Pose::Identity();  // the shape's local frame (see SynthShape); the
                                               // pose before the move, if any
    Eigen::Vector3d size_m{0.5, 0.5, 0.5};     // shape parameters, m (see SynthShape), > 0
    std::uint8_t object_id = 1;                // index into SynthSceneDescription::objects, >= 1
    SynthMaterial material;
    std::optional<Pose> world_from_local_after;  // rigid pose from moved_at_ns on; unset = static
    Timestamp moved_at_ns = 0;  // time of the move, ns (same clock as CameraAt); must stay 0
                                // when world_from_local_after is unset

    /// True if the primitive has a second pose.
    bool moves() const { return world_from_local_after.has_value(); }
    /// The pose at time t: world_from_local before moved_at_ns, world_from_local_after from it on.
    const Pose& WorldFromLocalAt(Timestamp t) const {
        return moves() && t >= moved_at_ns ? *world_from_local_after : world_from_local;
    }
    /// The pose after every move (world_from_local_after if set, else world_from_local).
    const Pose& FinalWorldFromLocal() const {
        return moves() ? *world_from_local_after : world_from_local;
    }

    /// @throws vantage::InvalidArgument on a non-rigid pose (either one), a non-positive size, a
    ///         bad material, or a moved_at_ns != 0 without world_from_local_after.
    void Validate() const;
};

/// An object: one or more primitives sharing an object id (a table = top + legs).
struct SynthObject {
    std::string name;
    bool ir_absorbing = false;  // the depth sensor never returns depth on it (black fabric)
};

/// Smooth hand-held-like camera path (see SyntheticScene::CameraAt). With tau = (t -
/// kSynthEpochNs) in seconds and phases phi_* drawn from the scene seed:
///   a        = phi_0 + angular_speed_rad_s * tau
///   r        = orbit_radius_m + radius_amplitude_m * sin(0.31 tau + phi_r)
///   h        = height_m + height_amplitude_m * sin(0.43 tau + phi_h)
///   position = orbit_center_w + (r cos a, h, r sin a) + shake_translation
///   target   = target_w + target_amplitude_m * (sin(0.29 tau + phi_x),
///              0.5 sin(0.53 tau + phi_y), sin(0.23 tau + phi_z))
///   rotation = look_at(position - shake, target, world +y up)
///              * Rz(roll_amplitude_rad * sin(0.37 tau + phi_roll)) * exp(shake_rotation)
/// Each shake component (3 translations in the world, 3 small rotations about the camera axes)
/// is a sum of three sines with weights 0.6, 0.3, 0.1 and seed-dependent frequencies in
/// [1.5, 7] Hz and phases, scaled by shake_translation_m or shake_rotation_rad (its bound).
struct SynthCameraPath {
    Eigen::Vector3d orbit_center_w{0.0, 0.0, 0.0};  // orbit centre on the floor, m
    double orbit_radius_m = 1.5;                    // mean horizontal radius, m, > 0
    double radius_amplitude_m = 0.15;               // radius oscillation, m, in [0, radius)
    double height_m = 1.4;                          // mean camera height above the centre, m
    double height_amplitude_m = 0.1;                // height oscillation, m, >= 0
    double angular_speed_rad_s = 0.2;               // orbit speed, rad/s, finite
    Eigen::Vector3d target_w{0.0, 0.7, 0.0};        // mean look-at point, m
    double target_amplitude_m = 0.12;               // look-at point wander, m, >= 0
    double roll_amplitude_rad = 0.05;               // slow roll about the optical axis, rad, >= 0
    double shake_translation_m = 0.002;             // high-frequency shake bound, m, >= 0
    double shake_rotation_rad = 0.003;              // high-frequency shake bound, rad, >= 0

    /// @throws vantage::InvalidArgument on a non-finite or out-of-range field.
    void Validate() const;
};

/// Everything that defines a scene apart from the seed.
struct SynthSceneDescription {
    std::vector<SynthObject> objects;        // index = object id; objects[0] = "none" (misses)
    std::vector<SynthPrimitive> primitives;  // object_id in [1, objects.size())
    Eigen::Vector3d light_w{0.5, 2.6, 0.3};  // point light position (no shadows), world, m
    double ambient = 0.35;                   // ambient light fraction, [0, 1]
    SynthCameraPath path;

    /// @throws vantage::InvalidArgument if objects is empty or has more than 256 entries, a
    ///         primitive is invalid or references a missing object, or ambient / light is bad.
    void Validate() const;
};

/// Object ids of the default scene (SyntheticScene::DefaultDescription()).
enum class SynthDefaultObject : std::uint8_t {
    kNone = 0,
    kFloor,
    kCeiling,
    kWallXMin,
    kWallXMax,
    kWallZMin,
    kWallZMax,
    kTable,        // top + four legs
    kCrate,        // yawed box on the floor
    kTableSphere,  // sphere resting on the table
    kFloorSphere,  // sphere resting on the floor
    kCan,          // capped cylinder lying on the table
    kPanel,        // 1 cm thick upright panel
    kPole,         // 2 cm diameter vertical pole
    kRamp,         // slanted finite rectangle leaning on the floor
    kIrBox,        // IR-absorbing box on the table (no sensor depth)
    kCount
};

/// Exact ground truth of one view. All images have the size of the intrinsics rendered with.
struct SynthRender {
    DepthImage depth_m;       // z-depth (not ray length), m, 0 = miss
    ColorImage color;         // BGR8, Lambert + ambient shaded texture, black on a miss
    cv::Mat1b object_id;      // SynthSceneDescription object id, 0 = miss
    cv::Mat3f normal_in_cam;  // unit surface normal facing the camera, camera frame; 0 on a miss
};

/// Nearest intersection of a ray with the scene.
struct SynthRayHit {
    double distance_m = std::numeric_limits<double>::infinity();  // along the unit ray, m
    std::uint8_t object_id = 0;                                   // 0 = miss
    int primitive_index = -1;                                     // -1 = miss
    Eigen::Vector3d normal_w = Eigen::Vector3d::Zero();  // unit, facing the ray origin, world

    bool hit() const { return primitive_index >= 0; }
};

/// Triangle mesh of the scene in the world frame, one closed (or, for rectangles, two-triangle)
/// piece per primitive. Flat primitives are exact. Curved ones are inscribed: every vertex lies
/// on the analytic surface and the mesh lies inside the (convex) primitive, no farther than
/// max_chord_error_m from its surface (a two-sided Hausdorff bound). Along a ray that meets the
/// surface at incidence theta the hit therefore moves by at most ~max_chord_error_m / cos(theta)
/// (and a ray may slip past a cylinder's rim within max_chord_error_m of it).
struct SynthMesh {
    std::vector<Eigen::Vector3d> vertices_w;          // m, world frame
    std::vector<std::array<std::uint8_t, 3>> colors;  // per vertex RGB8: the base colour
    std::vector<std::array<int, 3>> faces;            // counter-clockwise seen from outside
    double max_chord_error_m = 0;                     // achieved bound, m
};

/// An analytic scene with an exact ray caster and a depth-sensor model. Immutable after
/// construction: all const members are thread-safe.
class SyntheticScene {
  public:
    /// Default chord error of WriteGroundTruthMesh, m.
    static constexpr double kDefaultMeshChordErrorM = 0.5e-3;

    /// The seed drives the path's phases and shake, the value-noise textures and the sensor
    /// noise; the geometry does not depend on it.
    /// @throws vantage::InvalidArgument if description.Validate() throws.
    SyntheticScene(SynthSceneDescription description, std::uint64_t seed);

    /// The default furnished room (see the file comment and DefaultDescription()).
    static SyntheticScene CreateDefault(std::uint64_t seed);
    /// The default room: 6 walls, a table (top + 4 legs), a yawed crate, two spheres, a capped
    /// cylinder, a 1 cm panel, a 2 cm pole, a slanted rectangle and an IR-absorbing box.
    static SynthSceneDescription DefaultDescription();

    /// Kinect-like pinhole camera: 58 deg horizontal field of view, fx = fy =
    /// width / (2 tan 29 deg) (577.3 px at 640), cx = (width - 1) / 2, cy = (height - 1) / 2.
    /// @throws vantage::InvalidArgument unless width, height > 0.
    static PinholeIntrinsics Intrinsics(int width, int height);

    /// Exact world_from_cam of the camera path at any t (ns; path time 0 = kSynthEpochNs).
    /// A smooth (C-infinity) function of t.
    Pose CameraAt(Timestamp t) const;

    /// Exact CPU ray caster: one ray per pixel centre, nearest intersection over all primitives,
    /// computed in double (primitives whose projected bounding box misses a pixel are skipped,
    /// which never changes a hit). Depth is z-depth, 0 on a miss (none inside the default room).
    /// The scene as it is at time t (ns): every primitive at WorldFromLocalAt(t).
    /// Parallel over rows; the result does not depend on the thread count.
    /// @throws vantage::InvalidArgument if K is invalid or world_from_cam is not rigid.
    SynthRender RenderGroundTruth(const PinholeIntrinsics& K,
                                  const Pose& world_from_cam,
                                  Timestamp t) const;
    /// The scene at the start: every primitive at world_from_local, i.e. before any move (as
    /// at any t earlier than every moved_at_ns). For a scene without moving primitives it equals
    /// the timed overload at every t, bit for bit.
    /// @throws vantage::InvalidArgument if K is invalid or world_from_cam is not rigid.
    SynthRender RenderGroundTruth(const PinholeIntrinsics& K, const Pose& world_from_cam) const;

    /// Measured depth from a GT render (see SensorModelOptions for the rules). frame_seed
    /// selects the noise realisation; equal inputs give bit-identical outputs.
    /// @throws vantage::InvalidArgument if options are invalid or gt's images do not all have
    ///         K's size.
    DepthImage ApplySensorModel(const SynthRender& gt,
                                const PinholeIntrinsics& K,
                                const SensorModelOptions& options,
                                std::uint64_t frame_seed) const;

    /// Nearest hit of the ray origin_w + s * dir_w / |dir_w|, s > 0 (dir_w need not be unit),
    /// with every primitive at WorldFromLocalAt(t). A miss has distance +inf and object_id 0.
    /// Same intersection code as RenderGroundTruth.
    /// @throws vantage::InvalidArgument if origin_w or dir_w is not finite or dir_w is zero.
    SynthRayHit CastRay(const Eigen::Vector3d& origin_w,
                        const Eigen::Vector3d& dir_w,
                        Timestamp t) const;
    /// CastRay in the scene at the start (every primitive at world_from_local, as the
    /// two-argument RenderGroundTruth).
    /// @throws vantage::InvalidArgument if origin_w or dir_w is not finite or dir_w is zero.
    SynthRayHit CastRay(const Eigen::Vector3d& origin_w, const Eigen::Vector3d& dir_w) const;
    /// Euclidean distance to the nearest hit along dir_w (any length), m; +inf on a miss.
    double RayDistance(const Eigen::Vector3d& origin_w, const Eigen::Vector3d& dir_w) const {
        return CastRay(origin_w, dir_w).distance_m;
    }

    /// Tessellated ground truth (see SynthMesh) of the final state: every primitive at
    /// FinalWorldFromLocal(), i.e. after its move if it has one (the state a reconstruction of
    /// the whole sequence should converge to).
    /// @throws vantage::InvalidArgument unless max_chord_error_m > 0.
    SynthMesh GroundTruthMesh(double max_chord_error_m = kDefaultMeshChordErrorM) const;
    /// Writes GroundTruthMesh() (the final state) as a binary little-endian PLY: float x, y, z and
    /// uchar red, green, blue per vertex; faces as a uchar count and int indices. Written to a
    /// temporary name and renamed.
    /// @throws vantage::InvalidArgument unless max_chord_error_m > 0.
    /// @throws vantage::IoError if the file cannot be written.
    void WriteGroundTruthMesh(const std::string& ply_path,
                              double max_chord_error_m = kDefaultMeshChordErrorM) const;

    const SynthSceneDescription& description() const { return description_; }
    std::uint64_t seed() const { return seed_; }

  private:
    // Every primitive's pose at time t; nullopt = at the start (world_from_local).
    std::vector<Pose> PosesAt(std::optional<Timestamp> t) const;
    SynthRender Render(const PinholeIntrinsics& K,
                       const Pose& world_from_cam,
                       const std::vector<Pose>& world_from_local) const;
    SynthRayHit Cast(const Eigen::Vector3d& origin_w,
                     const Eigen::Vector3d& dir_w,
                     const std::vector<Pose>& world_from_local) const;

    // Seed-dependent constants of the camera path.
    struct PathPhases {
        double orbit = 0, radius = 0, height = 0, roll = 0;
        std::array<double, 3> target{};
        std::array<std::array<double, 3>, 6> shake_hz{};     // [axis][term], axes tx ty tz rx ry rz
        std::array<std::array<double, 3>, 6> shake_phase{};  // [axis][term], rad
    };

    SynthSceneDescription description_;
    std::uint64_t seed_ = 0;
    PathPhases phases_;
};

/// Options of WriteSyntheticSequence. The colour and depth cameras coincide (registered, same
/// intrinsics SyntheticScene::Intrinsics(width, height), color_from_depth = identity).
struct SynthOptions {
    std::uint64_t seed = 1;       // scene seed (camera shake, path phase, textures, noise)
    int num_color_frames = 90;    // colour frames, in [1, 1000000]
    int width = 640;              // image width, px, in [2, 8192]
    int height = 480;             // image height, px, in [2, 8192]
    double color_hz = 30.0;       // colour frame rate, Hz, in (0, 1e4]
    double depth_hz = 10.0;       // depth frame rate, Hz, in (0, 1e4]
    double depth_delay_s = 0.02;  // depth frame k is captured at k / depth_hz + depth_delay_s
                                  // after the epoch, s, in [0, 1e3]
    SensorModelOptions sensor;    // applied to every depth frame (frame seed = depth index)
    bool moved_object = false;    // true: one object of the room moves once, at the middle
                                  // colour frame (see SynthSequenceScene)

    /// @throws vantage::InvalidArgument naming the first invalid field (sensor included).
    void Validate() const;
};

/// The object that moves when SynthOptions::moved_object is set: the sphere on the table. It
/// slides across the table top, without rotating, by SynthMovedObjectOffsetW() = (-0.6, 0,
/// -0.1) m (0.61 m), between the can and the table's z_min edge. The table is at the centre of
/// the orbit, so for every seed both places stay in view of the whole camera path: after the
/// move the table top (and the floor beyond it) behind the old place is visible free space.
constexpr SynthDefaultObject kSynthMovedObject = SynthDefaultObject::kTableSphere;
/// Displacement of kSynthMovedObject, world frame, m.
inline Eigen::Vector3d SynthMovedObjectOffsetW() { return {-0.6, 0.0, -0.1}; }

/// The scene WriteSyntheticSequence renders: SyntheticScene::CreateDefault(options.seed), and,
/// when options.moved_object, every primitive of kSynthMovedObject gets
/// world_from_local_after = its pose translated by SynthMovedObjectOffsetW() and moved_at_ns =
/// the colour timestamp of frame num_color_frames / 2 (SynthColorTimestamps; rounded down), so
/// that colour frames from that index on, and depth frames from that time on, see it moved.
/// @throws vantage::InvalidArgument if options are invalid.
SyntheticScene SynthSequenceScene(const SynthOptions& options);

/// What WriteSyntheticSequence wrote.
struct SynthSummary {
    int num_color_frames = 0;
    int num_depth_frames = 0;
    int num_poses = 0;          // lines of groundtruth.txt (union of both streams' timestamps)
    double valid_fraction = 0;  // mean fraction of pixels with measured depth over depth frames
    PinholeIntrinsics K;        // of both cameras
    std::vector<Timestamp> color_timestamps;  // ns, increasing
    std::vector<Timestamp> depth_timestamps;  // ns, increasing
};

/// Colour capture times: kSynthEpochNs + round(i * 1e9 / color_hz), i < num_color_frames.
/// @throws vantage::InvalidArgument if options are invalid.
std::vector<Timestamp> SynthColorTimestamps(const SynthOptions& options);
/// Depth capture times: kSynthEpochNs + round(k * 1e9 / depth_hz + depth_delay_s * 1e9) for
/// every k >= 0 not later than the last colour timestamp (at least one frame is always written).
/// @throws vantage::InvalidArgument if options are invalid.
std::vector<Timestamp> SynthDepthTimestamps(const SynthOptions& options);

/// Formats t (ns) as seconds with exactly 9 decimals ("1000000000.033333333"), from the
/// integer value, so that the nanoseconds round-trip exactly.
std::string FormatTimestampSeconds(Timestamp t);

/// Renders SynthSequenceScene(options), each frame at its own timestamp (a moved object is
/// where it is at that time), and writes a TUM RGB-D folder:
///   rgb/<t>.png + rgb.txt             BGR8 colour at every colour timestamp;
///   depth/<t>.png + depth.txt         16-bit depth, 5000 units/m, sensor model applied,
///                                     rendered at the depth timestamps (own camera pose);
///   depth_gt/<t>.tiff + depth_gt.txt  exact float32 depth in metres in the colour camera at
///                                     every colour timestamp;
///   groundtruth.txt                   "t tx ty tz qx qy qz qw" (world_from_cam, qw >= 0) at the
///                                     sorted union of colour and depth timestamps;
///   camera.json                       Open3D PinholeCameraIntrinsic (column-major matrix);
///   mesh_gt.ply                       SyntheticScene::WriteGroundTruthMesh, world frame, the
///                                     final state (after the move, if any);
///   synth.json                        options echo, conventions, and "moves": one entry per
///                                     moving primitive (object name and id, primitive index,
///                                     moved_at_ns and as "<t>", both world_from_local poses as
///                                     translation [x, y, z] m and quaternion [x, y, z, w]).
/// <t> is FormatTimestampSeconds(t). out_dir is created if needed; existing files of the same
/// names are replaced (files of an earlier, longer run are not deleted; the lists are
/// authoritative).
/// @throws vantage::InvalidArgument if options are invalid.
/// @throws vantage::IoError if a directory or file cannot be written.
SynthSummary WriteSyntheticSequence(const SynthOptions& options, const std::string& out_dir);

}  // namespace vantage
