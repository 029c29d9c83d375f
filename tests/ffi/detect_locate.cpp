// The C++ twin of detect_locate.c, through the header-only wrapper stair.hpp:
// RAII handles, stair::Error, Span views. It feeds every view as RGBA8 with
// padded rows (converted from the scene's pixels) to exercise the strided
// path, and must still print exactly what the Rust API computes.
//
// usage: detect_locate_cpp SCENE_FILE   (the format of detect_locate.c)
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <vector>

#include <stair.hpp>

namespace {

struct ViewInput {
  std::string path;
  unsigned format = 0;
  std::size_t stride = 0;
  StairCamera camera{};
  std::vector<unsigned char> pixels;  // as converted to RGBA8
  std::size_t rgba_stride = 0;
};

std::vector<unsigned char> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot open " + path);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// Source pixel (r, g, b) of `format` at `p`, for the formats the scene uses.
void rgb_of(unsigned format, const unsigned char* p, unsigned char out[3]) {
  switch (format) {
    case STAIR_PIXEL_FORMAT_RGB8: out[0] = p[0]; out[1] = p[1]; out[2] = p[2]; break;
    case STAIR_PIXEL_FORMAT_BGR8: out[0] = p[2]; out[1] = p[1]; out[2] = p[0]; break;
    case STAIR_PIXEL_FORMAT_RGBA8: out[0] = p[0]; out[1] = p[1]; out[2] = p[2]; break;
    case STAIR_PIXEL_FORMAT_BGRA8: out[0] = p[2]; out[1] = p[1]; out[2] = p[0]; break;
    default: throw std::runtime_error("unsupported scene pixel format");
  }
}

std::size_t bytes_per_pixel(unsigned format) {
  return format == STAIR_PIXEL_FORMAT_RGBA8 || format == STAIR_PIXEL_FORMAT_BGRA8 ? 4 : 3;
}

StairImage image_of(const ViewInput& v) {
  return StairImage{v.pixels.data(), v.pixels.size(), v.camera.width, v.camera.height,
                    v.rgba_stride, STAIR_PIXEL_FORMAT_RGBA8};
}

template <typename F>
void expect_error(const char* name, F&& f) {
  try {
    f();
    std::printf("check %s 0 no exception\n", name);
  } catch (const stair::Error& e) {
    std::printf("check %s %d %s\n", name, static_cast<int>(e.code()), e.what());
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: detect_locate_cpp SCENE_FILE\n");
    return 2;
  }
  try {
    std::printf("version %s\n", stair::version().c_str());
    std::ifstream f(argv[1]);
    std::string word, model_path;
    double threshold = 0.1;
    StairLocatorConfig cfg = stair::Locator::default_config();
    std::size_t n = 0;
    f >> word >> model_path >> word >> threshold >> word >> cfg.grid_min[0] >> cfg.grid_min[1] >>
        cfg.grid_min[2] >> cfg.grid_max[0] >> cfg.grid_max[1] >> cfg.grid_max[2] >> cfg.cell >>
        word >> cfg.table_z >> word >> cfg.top_k >> word >> n;
    if (!f) throw std::runtime_error("bad scene file header");
    std::vector<ViewInput> in(n);
    for (ViewInput& v : in) {
      StairCamera& c = v.camera;
      f >> v.path >> v.format >> v.stride >> c.width >> c.height >> c.fx >> c.fy >> c.cx >> c.cy >>
          c.position[0] >> c.position[1] >> c.position[2] >> c.orientation[0] >> c.orientation[1] >>
          c.orientation[2] >> c.orientation[3];
      if (!f) throw std::runtime_error("bad scene file view line");
      std::vector<unsigned char> raw = read_file(v.path);
      v.rgba_stride = c.width * 4 + 12;  // padded rows
      v.pixels.assign(v.rgba_stride * c.height, 0xAB);
      const std::size_t bpp = bytes_per_pixel(v.format);
      for (std::uint32_t y = 0; y < c.height; y++) {
        for (std::uint32_t x = 0; x < c.width; x++) {
          unsigned char* o = &v.pixels[y * v.rgba_stride + x * 4];
          rgb_of(v.format, &raw.at(y * v.stride + x * bpp), o);
          o[3] = 255;
        }
      }
    }

    const stair::Model model(model_path);
    std::vector<stair::Detection> detections;
    std::vector<StairView> views;
    for (std::size_t i = 0; i < n; i++) {
      detections.push_back(model.detect(image_of(in[i]), in[i].camera, threshold));
      for (const StairCandidate& c : detections.back().candidates()) {
        std::printf("candidate %zu %.17g %.17g %.17g %.17g\n", i, c.u, c.v, c.probability,
                    c.wrist_angle);
      }
      const auto map = detections.back().map();
      if (map.values.size != static_cast<std::size_t>(map.rows) * map.cols || map.values.empty())
        throw std::runtime_error("probability map has the wrong size");
      views.push_back(detections.back().view());
    }
    const stair::Locator locator(cfg);
    for (const StairHypothesis& h : locator.locate(views)) {
      std::printf("hypothesis %.17g %.17g %.17g %.17g %.17g %u\n", h.position[0], h.position[1],
                  h.position[2], h.log_likelihood, h.wrist_angle, h.num_views);
    }

    // Failures surface as stair::Error with the library's code and message.
    expect_error("stride", [&] {
      StairImage bad = image_of(in[0]);
      bad.stride = 3;
      model.detect(bad, in[0].camera);
    });
    expect_error("nan_pose", [&] {
      StairCamera cam = in[0].camera;
      cam.orientation[2] = std::nan("");
      model.detect(image_of(in[0]), cam);
    });
    expect_error("missing_model_file", [] { stair::Model("/nonexistent/model.json"); });
    expect_error("one_view", [&] { locator.locate({views[0]}); });
    expect_error("span_at", [&] {
      try {
        detections[0].candidates().at(1u << 30);
      } catch (const std::out_of_range&) {
        throw stair::Error(STAIR_STATUS_INVALID_ARGUMENT, "out_of_range");
      }
    });
  } catch (const std::exception& e) {
    std::fprintf(stderr, "detect_locate_cpp: %s\n", e.what());
    return 1;
  }
  return 0;
}
