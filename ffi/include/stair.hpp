// stair.hpp: a thin header-only C++17 wrapper over stair.h (libstair).
//
// RAII owners for the library's objects, stair::Error (code + message) thrown
// for every failed call, and Span<T> (pointer + size) views over the
// library's arrays. Nothing here adds behaviour: each method is one C call.
//
//   stair::Model model("config/models/default.json");
//   stair::Detection d = model.detect(image, camera);   // image: StairImage
//   for (const StairCandidate& c : d.candidates()) ...
//   stair::Locator locator(stair::Locator::default_config());
//   std::vector<StairHypothesis> h = locator.locate({d.view(), d2.view()});
#ifndef STAIR_HPP
#define STAIR_HPP

#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "stair.h"

namespace stair {

// A failed libstair call: the status code and stair_last_error()'s message.
class Error : public std::runtime_error {
 public:
  Error(StairStatus code, const std::string& message)
      : std::runtime_error(message), code_(code) {}
  StairStatus code() const noexcept { return code_; }

 private:
  StairStatus code_;
};

// Throws stair::Error unless `status` is STAIR_STATUS_OK. The message is
// copied at once: the library's string is only valid until its next call.
inline void check(StairStatus status) {
  if (status != STAIR_STATUS_OK) {
    throw Error(status, stair_last_error());
  }
}

// A non-owning view of `size` contiguous elements (std::span without C++20).
template <typename T>
struct Span {
  const T* ptr = nullptr;
  std::size_t size = 0;

  const T* begin() const noexcept { return ptr; }
  const T* end() const noexcept { return ptr + size; }
  bool empty() const noexcept { return size == 0; }
  const T& operator[](std::size_t i) const noexcept { return ptr[i]; }
  const T& at(std::size_t i) const {
    if (i >= size) throw std::out_of_range("stair::Span::at");
    return ptr[i];
  }
};

inline std::string version() { return stair_version(); }

// Move-only owner of a C handle with its free function.
template <typename T, void (*Free)(T*)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(T* p) noexcept : p_(p) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : p_(std::exchange(o.p_, nullptr)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      Free(p_);
      p_ = std::exchange(o.p_, nullptr);
    }
    return *this;
  }
  ~Handle() { Free(p_); }
  T* get() const noexcept { return p_; }

 private:
  T* p_ = nullptr;
};

// The result of Model::detect; borrowed views stay valid while it lives.
class Detection {
 public:
  explicit Detection(StairDetection* d) noexcept : h_(d) {}

  Span<StairCandidate> candidates() const {
    Span<StairCandidate> s;
    check(stair_detection_candidates(h_.get(), &s.ptr, &s.size));
    return s;
  }

  // Row-major Eq. 1 probability map over the patch grid.
  struct Map {
    std::uint32_t rows = 0, cols = 0;
    Span<double> values;
  };
  Map map() const {
    Map m;
    check(stair_detection_map(h_.get(), &m.rows, &m.cols, &m.values.ptr));
    m.values.size = static_cast<std::size_t>(m.rows) * m.cols;
    return m;
  }

  // The camera and candidates as a locator view (borrows this detection).
  StairView view() const {
    StairView v;
    check(stair_detection_view(h_.get(), &v));
    return v;
  }

  const StairDetection* get() const noexcept { return h_.get(); }

 private:
  Handle<StairDetection, stair_detection_free> h_;
};

class Model {
 public:
  explicit Model(const std::string& path) {
    StairModel* m = nullptr;
    check(stair_model_load(path.c_str(), &m));
    h_ = Handle<StairModel, stair_model_free>(m);
  }

  // Candidates above `threshold` (0.1 in the paper); `object_class` empty
  // for the general model.
  Detection detect(const StairImage& image, const StairCamera& camera,
                   double threshold = 0.1,
                   const std::string& object_class = std::string()) const {
    StairDetection* d = nullptr;
    check(stair_detect(h_.get(), &image, &camera, threshold,
                       object_class.empty() ? nullptr : object_class.c_str(), &d));
    return Detection(d);
  }

  const StairModel* get() const noexcept { return h_.get(); }

 private:
  Handle<StairModel, stair_model_free> h_;
};

class Locator {
 public:
  static StairLocatorConfig default_config() {
    StairLocatorConfig c;
    check(stair_locator_config_default(&c));
    return c;
  }

  explicit Locator(const StairLocatorConfig& config) : top_k_(config.top_k) {
    StairLocator* l = nullptr;
    check(stair_locator_new(&config, &l));
    h_ = Handle<StairLocator, stair_locator_free>(l);
  }

  // Hypotheses best first; a buffer of top_k always suffices, so one call.
  std::vector<StairHypothesis> locate(const std::vector<StairView>& views) const {
    std::vector<StairHypothesis> out(top_k_);
    std::size_t n = 0;
    check(stair_locate(h_.get(), views.data(), views.size(), out.data(), out.size(), &n));
    out.resize(n);
    return out;
  }

  const StairLocator* get() const noexcept { return h_.get(); }

 private:
  std::size_t top_k_;
  Handle<StairLocator, stair_locator_free> h_;
};

}  // namespace stair

#endif  // STAIR_HPP
