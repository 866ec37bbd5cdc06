// Texture filtering accuracy: a checkerboard plane at grazing angles, each filter mode against a
// converged, analytic box-filtered reference (tests/texture_filter_check.h has the scene, the
// reference and the metrics; bench/bench_texture.cpp reports the same table).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "texture_filter_check.h"

namespace tc = barcast::texcheck;

namespace {

// Index of a band in tc::kBands.
size_t band(double lo, double hi) {
  for (size_t b = 0; b < tc::kBands.size(); ++b)
    if (tc::kBands[b].first == lo && tc::kBands[b].second == hi) return b;
  throw std::logic_error("no such band");
}

enum { kNearest, kBilinear, kTrilinear, kAnisotropic };

}  // namespace

TEST(TextureFilter, GrazingCheckerboardAgainstSupersampledReference) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "barcast_test_texture_filter";
  std::filesystem::create_directories(dir);
  const tc::FilterTable t = tc::filter_table((dir / "checker.exr").string());
  const std::string table = tc::format_table(t);
  std::printf("%s", table.c_str());
  RecordProperty("filter_table", table);
  for (size_t f = 0; f < t.rows.size(); ++f)
    for (const tc::BandMetrics& m : t.rows[f]) {
      char key[64];
      std::snprintf(key, sizeof key, "%s_%.0f_%.0f", tc::kFilters[f], m.lo, m.hi);
      RecordProperty(std::string(key) + "_rmse", std::to_string(m.rmse));
      RecordProperty(std::string(key) + "_blur", std::to_string(m.blur));
      RecordProperty(std::string(key) + "_aliasing", std::to_string(m.aliasing));
    }

  const size_t grazing = band(75, 85);
  const auto& aniso = t.rows[kAnisotropic][grazing];
  const auto& tri = t.rows[kTrilinear][grazing];
  ASSERT_GT(aniso.pixels, 5000u);  // the view really covers the band

  // The reference is converged: doubling the samples per axis moves it by far less than the
  // differences between the filters that the assertions below rest on.
  const double smallest_gap = std::min({tri.rmse - aniso.rmse, tri.aliasing - aniso.aliasing,
                                        t.rows[kBilinear][grazing].aliasing - tri.aliasing});
  EXPECT_LT(t.convergence_rms, 0.1 * smallest_gap) << "reference not converged against the filter differences";
  EXPECT_LT(t.convergence_max, 0.05);

  // The claims at 75-85 degrees.
  EXPECT_LT(aniso.blur, tri.blur) << "anisotropic must keep more contrast than trilinear";
  EXPECT_LT(aniso.aliasing, tri.aliasing) << "anisotropic must alias less than trilinear";
  for (int f : {kNearest, kBilinear})
    EXPECT_LT(tri.aliasing, t.rows[size_t(f)][grazing].aliasing) << "MIP-mapping must alias less than " << tc::kFilters[size_t(f)];
  for (int f : {kNearest, kBilinear, kTrilinear})
    EXPECT_LT(aniso.rmse, t.rows[size_t(f)][grazing].rmse) << "anisotropic must be closest to the reference, not "
                                                           << tc::kFilters[size_t(f)];
  // Each half of the band on its own, so the claim is not carried by one end of it. Blur as it is.
  // Aliasing as the share of the result's own contrast that is not the signal (aliasing /
  // std(result)): the absolute residual rewards a filter for blurring everything away (at 80-85
  // trilinear keeps a third of the reference's contrast, so little residual is left to count).
  for (const size_t b : {band(75, 80), band(80, 85)}) {
    const auto& a = t.rows[kAnisotropic][b];
    const auto& tr = t.rows[kTrilinear][b];
    EXPECT_LT(a.blur, tr.blur) << tc::kBands[b].first;
    EXPECT_LT(a.aliasing / a.std_result, tr.aliasing / tr.std_result) << tc::kBands[b].first;
  }
  EXPECT_LT(t.rows[kAnisotropic][band(75, 80)].aliasing, t.rows[kTrilinear][band(75, 80)].aliasing);
}

TEST(TextureFilter, IdenticalForAnyThreadCount) {
  // OIIO's lookups go through per-thread state and a shared tile cache: which thread fills a tile
  // first must not change any pixel. Every filter mode, 1 against 2 threads, bit for bit.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "barcast_test_texture_threads";
  std::filesystem::create_directories(dir);
  const std::string file = (dir / "checker.exr").string();
  tc::Checker{}.write(file);
  tc::PlaneSetup ps;
  ps.width = 160, ps.height = 120;
  for (const char* f : tc::kFilters) {
    const auto doc = tc::plane_scene(ps, file, f);
    const std::vector<double> one = tc::render_plane(doc, 1), two = tc::render_plane(doc, 2);
    ASSERT_EQ(one.size(), two.size());
    size_t differ = 0;
    for (size_t k = 0; k < one.size(); ++k) differ += one[k] != two[k];
    EXPECT_EQ(differ, 0u) << f;
    // The checker is there: black and white squares, not a blank frame.
    EXPECT_LT(*std::min_element(one.begin(), one.end()), 0.1) << f;
    EXPECT_GT(*std::max_element(one.begin(), one.end()), 0.9) << f;
  }
}
