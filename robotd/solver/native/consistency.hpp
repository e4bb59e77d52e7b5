// Eq. (8): the ZMP, the support polygon, the validity tests, the capture point and the
// admissible wrench of the correction (mirrors consistency.py).
#pragma once
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace robotd {

using Eigen::Vector2d;
using Eigen::Vector3d;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Polygon = std::vector<Vector2d>;  // counter-clockwise, world xy

constexpr double GRAVITY = 9.81;

// The checks of one consistency check, in the order they are reported.
enum Checks : unsigned {
  PULL = 1u << 0,
  FRICTION = 1u << 1,
  ZMP = 1u << 2,
  YAW = 1u << 3,
  MARGIN = 1u << 4,
  CAPTURE = 1u << 5,
};
constexpr unsigned VALIDITY = PULL | FRICTION | ZMP | YAW;  // the rest are margins
std::vector<std::string> check_names(unsigned failed);

struct Edge {
  double ax, ay, nx, ny;  // a corner and the inward unit normal
};

std::vector<Edge> polygon_edges(const Polygon& poly);
double signed_margin(const Polygon& poly, const Vector2d& p, const std::vector<Edge>& edges);
double signed_margin(const Polygon& poly, const Vector2d& p);
Polygon shrink(const Polygon& poly, double margin);
Vector2d clamp_into(const Polygon& poly, const Vector2d& p);
double torsion_radius(const Polygon& poly, const Vector2d& p);
double yaw_capacity(double mu, double fz, const Polygon& poly, const Vector2d& p);

struct Check {
  Vector6d wrench;
  Vector2d zmp;
  double zmp_margin;
  Vector2d capture_point;
  double capture_margin;
  unsigned failed = 0;
  bool valid_all() const { return failed == 0; }
  static Check none();  // no check ran: NaN everywhere, nothing failed
};

Check check(const Vector6d& wrench, const Polygon& polygon, double mu, const Vector3d& com,
            const Vector3d& vcom, double capture_margin, double z0, bool check_capture,
            double zmp_margin);

struct Admissible {
  Vector6d wrench;
  Vector2d zmp;
};

Admissible admissible_wrench(const Check& chk, const Polygon& polygon, double mu, double mass,
                             const Vector3d& com, double zmp_margin, double capture_target,
                             double capture_gain, double z0, double fz_min_ratio = 0.2);

// The support polygon of the active contacts, its hull kept while it still is one (HullCache).
class HullCache {
 public:
  // key: identities of the contacts; pts: their soles' corners in world xy, contact by contact.
  Polygon polygon(const std::vector<long long>& key, const std::vector<Vector2d>& pts);

 private:
  bool still_hull(const std::vector<Vector2d>& pts) const;
  bool has_key_ = false;
  std::vector<long long> key_;
  std::vector<int> idx_;
};

Polygon convex_hull(const std::vector<Vector2d>& points);

}  // namespace robotd
