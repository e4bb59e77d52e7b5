#include "consistency.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace robotd {

namespace {
constexpr double INF = std::numeric_limits<double>::infinity();
constexpr double NaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

std::vector<std::string> check_names(unsigned failed) {
  static const char* names[] = {"pull", "friction", "zmp", "yaw", "margin", "capture"};
  std::vector<std::string> out;
  for (unsigned i = 0; i < 6; ++i)
    if (failed & (1u << i)) out.emplace_back(names[i]);
  return out;
}

std::vector<Edge> polygon_edges(const Polygon& poly) {
  std::vector<Edge> out;
  const size_t n = poly.size();
  for (size_t i = 0; i < n; ++i) {
    const Vector2d& a = poly[i];
    const Vector2d& b = poly[(i + 1) % n];
    double ex = b[0] - a[0], ey = b[1] - a[1];
    double length = std::hypot(ex, ey);
    if (length > 1e-12) out.push_back({a[0], a[1], -ey / length, ex / length});
  }
  return out;
}

double signed_margin(const Polygon& poly, const Vector2d& p, const std::vector<Edge>& edges) {
  if (poly.size() < 3) return -INF;
  double best = INF;  // min() of an empty sequence raises in Python; never empty for a hull
  for (const auto& e : edges) best = std::min(best, e.nx * (p[0] - e.ax) + e.ny * (p[1] - e.ay));
  return best;
}

double signed_margin(const Polygon& poly, const Vector2d& p) {
  if (poly.size() < 3) return -INF;
  return signed_margin(poly, p, polygon_edges(poly));
}

Polygon shrink(const Polygon& poly, double margin) {
  if (margin <= 0 || poly.size() < 3) return poly;
  std::vector<Vector2d> region(poly.begin(), poly.end());
  for (const auto& e : polygon_edges(poly)) {
    std::vector<Vector2d> kept;
    const size_t n = region.size();
    for (size_t k = 0; k < n; ++k) {
      const Vector2d& c = region[k];
      const Vector2d& d = region[(k + n - 1) % n];
      double c_in = e.nx * (c[0] - e.ax) + e.ny * (c[1] - e.ay) - margin;
      double d_in = e.nx * (d[0] - e.ax) + e.ny * (d[1] - e.ay) - margin;
      if ((c_in >= 0) != (d_in >= 0)) {
        double s = d_in / (d_in - c_in);
        kept.emplace_back(d[0] + s * (c[0] - d[0]), d[1] + s * (c[1] - d[1]));
      }
      if (c_in >= 0) kept.push_back(c);
    }
    region = std::move(kept);
    if (region.size() < 3) break;
  }
  double cx = 0, cy = 0;
  for (const auto& p : poly) cx += p[0];
  for (const auto& p : poly) cy += p[1];
  cx /= static_cast<double>(poly.size());
  cy /= static_cast<double>(poly.size());
  std::vector<Vector2d> uniq;
  const size_t n = region.size();
  for (size_t k = 0; k < n; ++k) {
    const Vector2d& p = region[k];
    const Vector2d& q = region[(k + n - 1) % n];
    if (std::abs(p[0] - q[0]) + std::abs(p[1] - q[1]) > 1e-12) uniq.push_back(p);
  }
  if (uniq.size() < 3 || signed_margin(poly, Vector2d(cx, cy)) <= margin)
    return Polygon(3, Vector2d(cx, cy));
  double x0 = poly[0][0], y0 = poly[0][1];
  size_t first = 0;
  double best = INF;
  for (size_t k = 0; k < uniq.size(); ++k) {
    double d = (uniq[k][0] - x0) * (uniq[k][0] - x0) + (uniq[k][1] - y0) * (uniq[k][1] - y0);
    if (d < best) {
      best = d;
      first = k;
    }
  }
  Polygon out;
  for (size_t k = 0; k < uniq.size(); ++k) out.push_back(uniq[(first + k) % uniq.size()]);
  return out;
}

Vector2d clamp_into(const Polygon& poly, const Vector2d& p) {
  if (poly.empty()) return p;
  double xmin = INF, xmax = -INF, ymin = INF, ymax = -INF, sx = 0, sy = 0;
  for (const auto& c : poly) {
    xmin = std::min(xmin, c[0]);
    xmax = std::max(xmax, c[0]);
    ymin = std::min(ymin, c[1]);
    ymax = std::max(ymax, c[1]);
  }
  for (const auto& c : poly) sx += c[0];
  for (const auto& c : poly) sy += c[1];
  const double n = static_cast<double>(poly.size());
  if (poly.size() < 3 || std::max(xmax - xmin, ymax - ymin) < 1e-12) return {sx / n, sy / n};
  double px = p[0], py = p[1];
  if (signed_margin(poly, p) >= 0) return p;
  Vector2d best(px, py);
  double best_d = INF;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vector2d& a = poly[i];
    const Vector2d& b = poly[(i + 1) % poly.size()];
    double ex = b[0] - a[0], ey = b[1] - a[1];
    double t = std::min(std::max(((px - a[0]) * ex + (py - a[1]) * ey) /
                                     std::max(ex * ex + ey * ey, 1e-18),
                                 0.0),
                        1.0);
    double cx = a[0] + t * ex, cy = a[1] + t * ey;
    double d = (px - cx) * (px - cx) + (py - cy) * (py - cy);
    if (d < best_d) {
      best = Vector2d(cx, cy);
      best_d = d;
    }
  }
  return best;
}

double torsion_radius(const Polygon& poly, const Vector2d& p) {
  if (poly.size() < 3) return 0.0;
  double px = p[0], py = p[1];
  std::vector<Vector2d> region(poly.begin(), poly.end());
  std::vector<Vector2d> mirror;
  for (const auto& c : poly) mirror.emplace_back(2 * px - c[0], 2 * py - c[1]);
  const size_t m = mirror.size();
  for (size_t i = 0; i < m; ++i) {
    double ax = mirror[i][0], ay = mirror[i][1];
    double ex = mirror[(i + 1) % m][0] - ax, ey = mirror[(i + 1) % m][1] - ay;
    std::vector<Vector2d> kept;
    const size_t n = region.size();
    for (size_t k = 0; k < n; ++k) {
      double cx = region[k][0], cy = region[k][1];
      double dx = region[(k + n - 1) % n][0], dy = region[(k + n - 1) % n][1];
      bool c_in = ex * (cy - ay) - ey * (cx - ax) >= 0;
      bool d_in = ex * (dy - ay) - ey * (dx - ax) >= 0;
      if (c_in != d_in) {
        double den = ex * (cy - dy) - ey * (cx - dx);
        double s = den != 0.0 ? (ex * (ay - dy) - ey * (ax - dx)) / den : 0.0;
        kept.emplace_back(dx + s * (cx - dx), dy + s * (cy - dy));
      }
      if (c_in) kept.emplace_back(cx, cy);
    }
    region = std::move(kept);
    if (region.size() < 3) return 0.0;
  }
  double sum = 0;
  for (const auto& c : region) sum += std::hypot(c[0] - px, c[1] - py);
  return 0.5 * sum / static_cast<double>(region.size());
}

double yaw_capacity(double mu, double fz, const Polygon& poly, const Vector2d& p) {
  return mu * std::max(fz, 0.0) * torsion_radius(poly, p);
}

Check Check::none() {
  Check c;
  c.wrench.setConstant(NaN);
  c.zmp.setConstant(NaN);
  c.zmp_margin = NaN;
  c.capture_point.setConstant(NaN);
  c.capture_margin = NaN;
  c.failed = 0;
  return c;
}

Check check(const Vector6d& wrench, const Polygon& polygon, double mu, const Vector3d& com,
            const Vector3d& vcom, double capture_margin, double z0, bool check_capture,
            double zmp_margin) {
  double fx = wrench[0], fy = wrench[1], fz = wrench[2], nx = wrench[3], ny = wrench[4],
         nz = wrench[5];
  double den = std::abs(fz) > 1e-9 ? fz : 1e-9;
  double zx = (-ny + z0 * fx) / den, zy = (nx + z0 * fy) / den;
  double omega = std::sqrt(GRAVITY / std::max(com[2] - z0, 1e-3));
  double xx = com[0] + vcom[0] / omega, xy = com[1] + vcom[1] / omega;
  std::vector<Edge> edges = polygon.size() >= 3 ? polygon_edges(polygon) : std::vector<Edge>();
  Vector2d zmp(zx, zy), xi(xx, xy);
  double margin = signed_margin(polygon, zmp, edges);
  double xi_margin = signed_margin(polygon, xi, edges);
  unsigned failed = 0;
  if (!(fz > 0)) failed |= PULL;
  if (std::hypot(fx, fy) > mu * std::max(fz, 0.0)) failed |= FRICTION;
  if (margin < 0) {
    failed |= ZMP;
  } else {
    double yaw = std::abs(nz - (zx * fy - zy * fx));
    if (yaw > mu * std::max(fz, 0.0) * (2.0 / 3.0) * margin &&
        yaw > yaw_capacity(mu, fz, polygon, zmp))
      failed |= YAW;
  }
  if (0 <= margin && margin < zmp_margin) failed |= MARGIN;
  if (check_capture && xi_margin < zmp_margin + capture_margin) failed |= CAPTURE;
  Check c;
  c.wrench = wrench;
  c.zmp = zmp;
  c.zmp_margin = margin;
  c.capture_point = xi;
  c.capture_margin = xi_margin;
  c.failed = failed;
  return c;
}

Admissible admissible_wrench(const Check& chk, const Polygon& polygon, double mu, double mass,
                             const Vector3d& com, double zmp_margin, double capture_target,
                             double capture_gain, double z0, double fz_min_ratio) {
  Vector3d f = chk.wrench.head<3>(), n = chk.wrench.tail<3>();
  const Vector2d& p_old = chk.zmp;
  double tau_z = n[2] - (p_old[0] * f[1] - p_old[1] * f[0]);
  double fz = std::max(f[2], fz_min_ratio * mass * GRAVITY);
  Polygon inner = shrink(polygon, zmp_margin);
  Vector2d p;
  if (chk.failed & CAPTURE) {
    const Vector2d& xi = chk.capture_point;
    Vector2d xi_ref = clamp_into(shrink(polygon, capture_target), xi);
    p = clamp_into(inner, xi + capture_gain * (xi - xi_ref));
  } else {
    p = clamp_into(inner, p_old);
  }
  double omega2 = GRAVITY / std::max(com[2] - z0, 1e-3);
  Vector2d f_xy = mass * omega2 * (com.head<2>() - p);
  double limit = 0.9 * mu * fz;
  double norm = std::hypot(f_xy[0], f_xy[1]);
  if (norm > limit) f_xy = f_xy * (limit / norm);
  if (std::abs(tau_z) > 0.9 * mu * fz * 0.5 * std::max(signed_margin(polygon, p), 0.0)) {
    double tau_limit = 0.9 * yaw_capacity(mu, fz, polygon, p);
    tau_z = std::min(std::max(tau_z, -tau_limit), tau_limit);
  }
  Vector6d out;
  out << f_xy[0], f_xy[1], fz, p[1] * fz - z0 * f_xy[1], -p[0] * fz + z0 * f_xy[0],
      p[0] * f_xy[1] - p[1] * f_xy[0] + tau_z;
  return {out, p};
}

Polygon convex_hull(const std::vector<Vector2d>& points) {
  std::vector<std::pair<double, double>> pts;
  for (const auto& p : points) pts.emplace_back(p[0], p[1]);
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  Polygon out;
  if (pts.size() < 3) {
    for (const auto& p : pts) out.emplace_back(p.first, p.second);
    return out;
  }
  auto cross = [](const std::pair<double, double>& o, const std::pair<double, double>& a,
                  const std::pair<double, double>& b) {
    return (a.first - o.first) * (b.second - o.second) -
           (a.second - o.second) * (b.first - o.first);
  };
  std::vector<std::pair<double, double>> lower, upper;
  for (const auto& p : pts) {
    while (lower.size() >= 2 && cross(lower[lower.size() - 2], lower.back(), p) <= 0)
      lower.pop_back();
    lower.push_back(p);
  }
  for (auto it = pts.rbegin(); it != pts.rend(); ++it) {
    while (upper.size() >= 2 && cross(upper[upper.size() - 2], upper.back(), *it) <= 0)
      upper.pop_back();
    upper.push_back(*it);
  }
  for (size_t i = 0; i + 1 < lower.size(); ++i) out.emplace_back(lower[i].first, lower[i].second);
  for (size_t i = 0; i + 1 < upper.size(); ++i) out.emplace_back(upper[i].first, upper[i].second);
  return out;
}

bool HullCache::still_hull(const std::vector<Vector2d>& pts) const {
  const size_t n = idx_.size();
  if (n < 3) return false;
  for (size_t k = 0; k < n; ++k) {
    const Vector2d& a = pts[static_cast<size_t>(idx_[k])];
    const Vector2d& b = pts[static_cast<size_t>(idx_[(k + 1) % n])];
    double ex = b[0] - a[0], ey = b[1] - a[1];
    for (const auto& p : pts)
      if (ex * (p[1] - a[1]) - ey * (p[0] - a[0]) < -1e-13) return false;
  }
  return true;
}

Polygon HullCache::polygon(const std::vector<long long>& key, const std::vector<Vector2d>& pts) {
  if (key.empty()) return {};
  bool same = has_key_ && key == key_;
  if (same && still_hull(pts)) {
    Polygon out;
    for (int i : idx_) out.push_back(pts[static_cast<size_t>(i)]);
    return out;
  }
  Polygon hull = convex_hull(pts);
  idx_.clear();
  for (const auto& h : hull) {
    int found = -1;
    for (size_t i = 0; i < pts.size(); ++i)
      if (pts[i][0] == h[0] && pts[i][1] == h[1]) found = static_cast<int>(i);  // the last
    idx_.push_back(found);
  }
  key_ = key;
  has_key_ = true;
  return hull;
}

}  // namespace robotd
