/* A lab C program using libstair: detect grasp candidates in each view of a
 * scene, locate the 3-D grasp point, print both; then probe the argument
 * checks. tests/ffi/interop.rs writes the scene and compares the output with
 * the Rust API's results.
 *
 * usage: detect_locate SCENE_FILE
 * SCENE_FILE (whitespace-separated):
 *   model PATH
 *   threshold T
 *   grid MINX MINY MINZ MAXX MAXY MAXZ CELL
 *   table_z Z
 *   top_k K
 *   views N
 *   then N lines: RAW_FILE PIXEL_FORMAT STRIDE WIDTH HEIGHT FX FY CX CY PX PY PZ QW QX QY QZ
 *
 * Output lines: "candidate VIEW U V P ANGLE", "hypothesis X Y Z LL ANGLE VIEWS",
 * "check NAME STATUS MESSAGE"; numbers as %.17g so they parse back exactly. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stair.h>

#define MAX_VIEWS 8

struct view_input {
  char path[1024];
  unsigned format;
  size_t stride;
  StairCamera camera;
  unsigned char *data;
  size_t len;
};

static void die(const char *what) {
  fprintf(stderr, "detect_locate: %s: %s\n", what, stair_last_error());
  exit(1);
}

static unsigned char *read_file(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f) {
    fprintf(stderr, "detect_locate: cannot open %s\n", path);
    exit(1);
  }
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char *buf = malloc(n > 0 ? (size_t)n : 1);
  if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) {
    fprintf(stderr, "detect_locate: cannot read %s\n", path);
    exit(1);
  }
  fclose(f);
  *len = (size_t)n;
  return buf;
}

static void expect_word(FILE *f, const char *word) {
  char got[64];
  if (fscanf(f, "%63s", got) != 1 || strcmp(got, word) != 0) {
    fprintf(stderr, "detect_locate: scene file: expected '%s'\n", word);
    exit(1);
  }
}

/* Prints the status and message of a call that is expected to fail. */
static void report(const char *name, StairStatus s) {
  printf("check %s %d %s\n", name, (int)s, stair_last_error());
}

static void probe_checks(const StairModel *model, const struct view_input *v,
                         const StairLocator *locator, const StairView *views, size_t n) {
  StairImage img = {v->data, v->len, v->camera.width, v->camera.height, v->stride, v->format};
  StairDetection *d = (StairDetection *)&img; /* must be reset to NULL on failure */
  report("null_image", stair_detect(model, NULL, &v->camera, 0.1, NULL, &d));
  if (d != NULL) {
    printf("check out_not_reset 1 *out was left non-NULL\n");
  }
  StairImage bad = img;
  bad.stride = 2;
  report("stride", stair_detect(model, &bad, &v->camera, 0.1, NULL, &d));
  bad = img;
  bad.pixel_format = 42;
  report("format", stair_detect(model, &bad, &v->camera, 0.1, NULL, &d));
  bad = img;
  bad.len = img.len - 1;
  report("short_buffer", stair_detect(model, &bad, &v->camera, 0.1, NULL, &d));
  bad = img;
  bad.data = NULL;
  report("null_data", stair_detect(model, &bad, &v->camera, 0.1, NULL, &d));
  StairCamera cam = v->camera;
  cam.position[1] = NAN;
  report("nan_pose", stair_detect(model, &img, &cam, 0.1, NULL, &d));
  report("null_model", stair_detect(NULL, &img, &v->camera, 0.1, NULL, &d));
  report("bad_threshold", stair_detect(model, &img, &v->camera, 1.5, NULL, &d));
  StairModel *m = NULL;
  report("missing_model_file", stair_model_load("/nonexistent/model.json", &m));

  StairView broken[MAX_VIEWS];
  memcpy(broken, views, n * sizeof *views);
  broken[1].candidates = NULL;
  report("null_candidates", stair_locate(locator, broken, n, NULL, 0, &(size_t){0}));
  memcpy(broken, views, n * sizeof *views);
  broken[0].camera.orientation[0] = NAN;
  report("nan_view_pose", stair_locate(locator, broken, n, NULL, 0, &(size_t){0}));
  StairHypothesis one;
  size_t count = 0;
  report("small_output", stair_locate(locator, views, n, &one, 0, &count));
  printf("check small_output_count %zu\n", count);
  report("one_view", stair_locate(locator, views, 1, &one, 1, &count));

  StairLocatorConfig cfg;
  stair_locator_config_default(&cfg);
  cfg.cell = -1.0;
  StairLocator *l = NULL;
  report("bad_cell", stair_locator_new(&cfg, &l));
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: detect_locate SCENE_FILE\n");
    return 2;
  }
  printf("version %s\n", stair_version());
  FILE *f = fopen(argv[1], "r");
  if (!f) {
    fprintf(stderr, "detect_locate: cannot open %s\n", argv[1]);
    return 1;
  }
  char model_path[1024];
  double threshold;
  StairLocatorConfig cfg;
  if (stair_locator_config_default(&cfg) != STAIR_STATUS_OK) die("default config");
  size_t n = 0;
  expect_word(f, "model");
  if (fscanf(f, "%1023s", model_path) != 1) return 1;
  expect_word(f, "threshold");
  if (fscanf(f, "%lf", &threshold) != 1) return 1;
  expect_word(f, "grid");
  if (fscanf(f, "%lf %lf %lf %lf %lf %lf %lf", &cfg.grid_min[0], &cfg.grid_min[1], &cfg.grid_min[2],
             &cfg.grid_max[0], &cfg.grid_max[1], &cfg.grid_max[2], &cfg.cell) != 7)
    return 1;
  expect_word(f, "table_z");
  if (fscanf(f, "%lf", &cfg.table_z) != 1) return 1;
  expect_word(f, "top_k");
  if (fscanf(f, "%u", &cfg.top_k) != 1) return 1;
  expect_word(f, "views");
  if (fscanf(f, "%zu", &n) != 1 || n < 2 || n > MAX_VIEWS) return 1;
  struct view_input in[MAX_VIEWS];
  for (size_t i = 0; i < n; i++) {
    StairCamera *c = &in[i].camera;
    if (fscanf(f, "%1023s %u %zu %u %u %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", in[i].path,
               &in[i].format, &in[i].stride, &c->width, &c->height, &c->fx, &c->fy, &c->cx, &c->cy,
               &c->position[0], &c->position[1], &c->position[2], &c->orientation[0],
               &c->orientation[1], &c->orientation[2], &c->orientation[3]) != 16) {
      fprintf(stderr, "detect_locate: scene file: bad view line %zu\n", i);
      return 1;
    }
    in[i].data = read_file(in[i].path, &in[i].len);
  }
  fclose(f);

  StairModel *model = NULL;
  if (stair_model_load(model_path, &model) != STAIR_STATUS_OK) die("loading the model");
  StairDetection *det[MAX_VIEWS] = {0};
  StairView views[MAX_VIEWS];
  for (size_t i = 0; i < n; i++) {
    StairImage img = {in[i].data, in[i].len, in[i].camera.width, in[i].camera.height,
                      in[i].stride, in[i].format};
    if (stair_detect(model, &img, &in[i].camera, threshold, NULL, &det[i]) != STAIR_STATUS_OK)
      die("detecting");
    const StairCandidate *c = NULL;
    size_t k = 0;
    if (stair_detection_candidates(det[i], &c, &k) != STAIR_STATUS_OK) die("candidates");
    for (size_t j = 0; j < k; j++) {
      printf("candidate %zu %.17g %.17g %.17g %.17g\n", i, c[j].u, c[j].v, c[j].probability,
             c[j].wrist_angle);
    }
    if (stair_detection_view(det[i], &views[i]) != STAIR_STATUS_OK) die("view");
  }

  StairLocator *locator = NULL;
  if (stair_locator_new(&cfg, &locator) != STAIR_STATUS_OK) die("creating the locator");
  size_t count = 0;
  /* The size query, then a buffer of exactly that size. */
  if (stair_locate(locator, views, n, NULL, 0, &count) != STAIR_STATUS_OK) die("locating");
  StairHypothesis *h = malloc((count ? count : 1) * sizeof *h);
  if (stair_locate(locator, views, n, h, count, &count) != STAIR_STATUS_OK) die("locating");
  for (size_t j = 0; j < count; j++) {
    printf("hypothesis %.17g %.17g %.17g %.17g %.17g %u\n", h[j].position[0], h[j].position[1],
           h[j].position[2], h[j].log_likelihood, h[j].wrist_angle, h[j].num_views);
  }
  free(h);

  probe_checks(model, &in[0], locator, views, n);

  stair_locator_free(locator);
  for (size_t i = 0; i < n; i++) {
    stair_detection_free(det[i]);
    free(in[i].data);
  }
  stair_model_free(model);
  stair_model_free(NULL); /* NULL is ignored */
  return 0;
}
