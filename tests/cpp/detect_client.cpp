// A lab C++ program talking to the stack's detector node over LCM, with the
// message types `lcm-gen -x` generates from lcmtypes/stair/*.lcm and
// Debian's LCM C++ API. It publishes a malformed image_t (data shorter than
// row_stride * height), then the real one, and prints the grasp_candidates_t
// the node answers the real one with.
//
// usage: detect_client URL IMAGE_CHANNEL CANDIDATES_CHANNEL SCENE_FILE
// SCENE_FILE is tests/ffi/detect_locate.c's format; view 0 is sent (its
// pixel format must be RGB8 or GRAY8, the formats image_t carries).
//
// Output: "image_utime T", "camera FX FY CX CY PX PY PZ QW QX QY QZ",
// "grid ROWS COLS", "candidate 0 U V P ANGLE" (numbers as %.17g).
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include <stair/grasp_candidates_t.hpp>
#include <stair/image_t.hpp>

namespace {

struct Reply {
  bool have = false;
  stair::grasp_candidates_t msg;
  void on(const lcm::ReceiveBuffer*, const std::string&, const stair::grasp_candidates_t* m) {
    // Only the answer to the good image (utime 2) counts.
    if (m->image_utime == 2) {
      msg = *m;
      have = true;
    }
  }
};

stair::image_t read_view0(const std::string& scene_file) {
  std::ifstream f(scene_file);
  std::string word, skip;
  std::size_t n = 0;
  // model P threshold T grid (7 numbers) table_z Z top_k K views N
  f >> word >> skip >> word >> skip >> word;
  for (int i = 0; i < 7; i++) f >> skip;
  f >> word >> skip >> word >> skip >> word >> n;
  stair::image_t img;
  std::string path;
  int format = 0, stride = 0;
  stair::camera_model_t& c = img.camera_model;
  f >> path >> format >> stride >> img.width >> img.height >> c.fx >> c.fy >> c.cx >> c.cy >>
      c.pose.position[0] >> c.pose.position[1] >> c.pose.position[2] >> c.pose.orientation[0] >>
      c.pose.orientation[1] >> c.pose.orientation[2] >> c.pose.orientation[3];
  if (!f || n < 1) throw std::runtime_error("bad scene file " + scene_file);
  if (format != stair::image_t::FORMAT_RGB8 && format != stair::image_t::FORMAT_GRAY8)
    throw std::runtime_error("view 0 must be RGB8 or GRAY8");
  std::ifstream raw(path, std::ios::binary);
  img.data.assign(std::istreambuf_iterator<char>(raw), std::istreambuf_iterator<char>());
  img.num_bytes = static_cast<int32_t>(img.data.size());
  img.row_stride = stride;
  img.pixel_format = static_cast<int8_t>(format);
  img.camera = "lab_camera";
  return img;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: detect_client URL IMAGE_CHANNEL CANDIDATES_CHANNEL SCENE_FILE\n");
    return 2;
  }
  try {
    lcm::LCM lcm(argv[1]);
    if (!lcm.good()) throw std::runtime_error(std::string("cannot open LCM at ") + argv[1]);
    Reply reply;
    lcm::Subscription* sub = lcm.subscribe(argv[3], &Reply::on, &reply);

    stair::image_t img = read_view0(argv[4]);
    stair::image_t bad = img;
    bad.utime = 1;
    bad.data.resize(bad.data.size() / 2);
    bad.num_bytes = static_cast<int32_t>(bad.data.size());
    if (lcm.publish(argv[2], &bad) != 0) throw std::runtime_error("publishing the bad image");
    img.utime = 2;
    if (lcm.publish(argv[2], &img) != 0) throw std::runtime_error("publishing the image");

    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!reply.have && std::chrono::steady_clock::now() < deadline) {
      if (lcm.handleTimeout(200) < 0) throw std::runtime_error("lcm handle failed");
    }
    lcm.unsubscribe(sub);
    if (!reply.have) throw std::runtime_error("no grasp_candidates_t for the image within 60 s");

    const stair::grasp_candidates_t& m = reply.msg;
    const stair::camera_model_t& c = m.camera_model;
    std::printf("image_utime %lld\n", static_cast<long long>(m.image_utime));
    std::printf("camera %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", c.fx,
                c.fy, c.cx, c.cy, c.pose.position[0], c.pose.position[1], c.pose.position[2],
                c.pose.orientation[0], c.pose.orientation[1], c.pose.orientation[2],
                c.pose.orientation[3]);
    std::printf("source %s %dx%d model %s\n", m.camera.c_str(), m.image_width, m.image_height,
                m.model.c_str());
    std::printf("grid %d %d\n", m.grid_rows, m.grid_cols);
    for (const stair::grasp_candidate_t& k : m.candidates) {
      std::printf("candidate 0 %.17g %.17g %.17g %.17g\n", k.u, k.v, k.probability, k.wrist_angle);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "detect_client: %s\n", e.what());
    return 1;
  }
  return 0;
}
