// TUM rgb.txt / depth.txt lists ("timestamp filename"), as ReadTum parses them.
#include <sstream>

#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"

VANTAGE_FUZZ_TARGET(tum_list) {
    std::istringstream in(vantage::fuzz::AsString(data, size));
    vantage::internal::LineReader reader(in, "depth.txt");
    try {
        const auto items = vantage::internal::ParseTumList(reader, "root", false);
        for (std::size_t i = 1; i < items.size(); ++i) {
            VANTAGE_FUZZ_CHECK(items[i].t > items[i - 1].t);
        }
    } catch (const vantage::Error&) {
    }
    return 0;
}
