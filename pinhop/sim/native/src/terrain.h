// The terrain: a piecewise-linear height profile, or any profile through callbacks into
// Python. A part of api.cpp's one translation unit (see there).
#pragma once

#include "common.h"

namespace {

typedef double (*TerrainFn)(double);

// A piecewise-linear height profile: piece i (between edges[i-1] and edges[i], the
// right-hand piece at an edge) is h(x) = base[i] + slope[i] (x - ref[i]). Or any profile
// through two callbacks (height, slope) into Python: general, and about 3x slower.
struct Terrain {
  std::vector<double> edges, ref, base, slope;
  TerrainFn fn_height = nullptr, fn_slope = nullptr;
  size_t piece(double x) const {
    return static_cast<size_t>(std::upper_bound(edges.begin(), edges.end(), x) - edges.begin());
  }
  double height(double x) const {
    if (fn_height != nullptr) return fn_height(x);
    size_t i = piece(x);
    return base[i] + slope[i] * (x - ref[i]);
  }
  double slope_at(double x) const {
    if (fn_slope != nullptr) return fn_slope(x);
    return slope[piece(x)];
  }
  // piece i's line (extended beyond the piece), its ends, and whether pieces i - 1 and i
  // meet without a jump at edges[i - 1] (one surface: a kink, not a step)
  double line(size_t i, double x) const { return base[i] + slope[i] * (x - ref[i]); }
  double x0(size_t i) const { return i == 0 ? -kInf : edges[i - 1]; }
  double x1(size_t i) const { return i + 1 == ref.size() ? kInf : edges[i]; }
  bool joined(size_t i) const {
    double e = edges[i - 1];
    return std::fabs(line(i - 1, e) - line(i, e)) <= 1e-9;
  }
};

}  // namespace
