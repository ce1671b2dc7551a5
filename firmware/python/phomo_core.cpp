// phomo_core: the numerical core from Python (pybind11). Images are numpy arrays read in
// place (uint8, uint16, float32 or float64, 2-D, rows of contiguous pixels; any row stride):
// no copy, as the controller reads an LCM image. The module is named phomo_core: `phomo` is
// the Python package of the LCM message types (firmware/lcmtypes), to which the build appends a
// lookup of this module's names (firmware/python/phomo_init_tail.py): `phomo.moments` works too.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "config.hpp"
#include "homography.hpp"
#include "interaction.hpp"
#include "moment_features.hpp"
#include "moments.hpp"
#include "servo.hpp"

namespace py = pybind11;
using namespace phomo;

namespace {

// The array as the core's image view; the array must outlive the view (the callers below hold
// it for the call).
ImageView view_of(const py::array& a, const Intrinsics* cam) {
  if (a.ndim() != 2) throw py::value_error("an image is a 2-D array (rows, columns), got " + std::to_string(a.ndim()) + "-D");
  PixelType t;
  if (a.dtype().is(py::dtype::of<std::uint8_t>())) t = PixelType::u8;
  else if (a.dtype().is(py::dtype::of<std::uint16_t>())) t = PixelType::u16;
  else if (a.dtype().is(py::dtype::of<float>())) t = PixelType::f32;
  else if (a.dtype().is(py::dtype::of<double>())) t = PixelType::f64;
  else throw py::value_error("image dtype must be uint8, uint16, float32 or float64 (intensities: full scale, or [0, 1] for floats)");
  if (a.strides(1) != static_cast<py::ssize_t>(a.itemsize()) || a.strides(0) <= 0)
    throw py::value_error("image rows must be contiguous pixels (numpy.ascontiguousarray makes them so)");
  ImageView v{static_cast<const std::uint8_t*>(a.data()), static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)),
              static_cast<std::size_t>(a.strides(0)), t};
  if (!v.consistent()) throw py::value_error("image rows are not aligned to their pixel type");
  if (cam && (v.width != cam->width || v.height != cam->height))
    throw py::value_error("image is " + std::to_string(v.width) + "x" + std::to_string(v.height) + " but the camera is " +
                          std::to_string(cam->width) + "x" + std::to_string(cam->height));
  return v;
}

Weight make_weight(const std::string& kind, double K, double a, double border, const Intrinsics& cam) {
  Weight w;
  if (!parse_weight_kind(kind, &w.kind)) throw py::value_error("weight must be none, gauss or quartic, not " + kind);
  if (!(K > 0) || !std::isfinite(K)) throw py::value_error("K must be positive");
  w.K = K;
  if (w.kind != WeightKind::none) {
    if (a >= 0 && std::isfinite(a)) {
      w.a = a;
    } else {
      if (!(border > 0 && border < K)) throw py::value_error("border must be in (0, K)");
      w.a = weight_a_for_border(w.kind, K, border, cam.r_border());
    }
  }
  return w;
}

void check(MomentStatus s) {
  if (s != MomentStatus::ok) throw std::runtime_error(moment_status_name(s));
}

// The moments of one image, m[moment_index(p, q)] for p + q <= order.
py::array_t<double> moments(const py::array& image, const Intrinsics& cam, const std::string& weight, double K, double a,
                            double border, int order) {
  if (order < 0 || order > kMaxOrder) throw py::value_error("order must be in [0, " + std::to_string(kMaxOrder) + "]");
  const ImageView v = view_of(image, &cam);
  const MomentModel model = make_moment_model(cam, make_weight(weight, K, a, border, cam), order);
  MomentData data = make_moment_data(model);
  check(compute_moments(model, data, v));
  py::array_t<double> out(moment_count(order));
  std::copy(data.m.begin(), data.m.begin() + moment_count(order), out.mutable_data());
  return out;
}

// The interaction matrix of each moment (rows vx vy vz wx wy wz) for the plane 1/Z = Ax + By + C.
py::array_t<double> moment_interaction(const py::array& image, const Intrinsics& cam, const std::string& weight, double K,
                                       double a, double border, int order, const std::array<double, 3>& plane) {
  if (order < 0 || order > kMaxOrder) throw py::value_error("order must be in [0, " + std::to_string(kMaxOrder) + "]");
  const ImageView v = view_of(image, &cam);
  const Weight w = make_weight(weight, K, a, border, cam);
  // from the moments up to `order`: the matrices of the orders up to order - extra_orders()
  const MomentModel model = make_moment_model(cam, w, order);
  MomentData data = make_moment_data(model);
  check(compute_moments(model, data, v));
  const InteractionModel im = make_interaction_model(w, order);
  py::array_t<double> out({static_cast<py::ssize_t>(im.l_count()), static_cast<py::ssize_t>(6)});
  evaluate_interaction(im, data.m.data(), Plane{plane[0], plane[1], plane[2]}, out.mutable_data());
  return out;
}

// The 4- or 6-DOF features of an image and their L_s (a* and alpha's branch from `desired`).
py::dict features(const py::array& image, const Intrinsics& cam, const std::string& set, const py::object& desired,
                  const std::string& weight, double K, double a, double border, const std::array<double, 3>& plane,
                  double z_star, int rs, const std::array<double, 2>& shift_deg) {
  FeatureParams fp;
  if (set == "4dof") fp.set = FeatureSet::dof4;
  else if (set == "6dof") fp.set = FeatureSet::dof6;
  else throw py::value_error("set must be 4dof or 6dof");
  if (rs < 1 || rs > 3) throw py::value_error("rs must be 1, 2 or 3");
  fp.rs = rs;
  fp.d1 = shift_deg[0] * M_PI / 180.0;
  fp.d2 = shift_deg[1] * M_PI / 180.0;
  const Plane pl{plane[0], plane[1], plane[2]};
  fp.z_star = z_star > 0 ? z_star : 1.0 / pl.C;
  if (!(fp.z_star > 0) || !std::isfinite(fp.z_star)) throw py::value_error("z_star must be positive (or a plane with C > 0)");
  const ImageView v = view_of(image, &cam);
  MomentFeatureModel fm = make_moment_feature_model(cam, make_weight(weight, K, a, border, cam), fp);
  MomentFeatureData fd = make_moment_feature_data(fm);
  FeatureVector s;
  FeatureMatrix L;
  if (!desired.is_none()) {  // as phomo-moments --desired: a* and the branch of alpha from it
    const py::array d = desired.cast<py::array>();
    const ImageView dv = view_of(d, &cam);
    check(compute_moments(fm.moments, fd.moments, dv));
    if (!(fd.moments.m[0] > 0)) throw std::runtime_error("the desired image is black: m00 = 0");
    fm.features.a_star = fd.moments.m[0];
    check(moment_features(fm, fd, dv, pl, &s, &L));
    fm.features.alpha_ref = s[alpha_index(fm.features)];
  } else {
    check(compute_moments(fm.moments, fd.moments, v));
    if (!(fd.moments.m[0] > 0)) throw std::runtime_error("the image is black: m00 = 0");
    fm.features.a_star = fd.moments.m[0];
  }
  check(moment_features(fm, fd, v, pl, &s, &L));
  const int n = fp.size();
  py::list names;
  py::array_t<double> values(n), Lout({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(6)});
  for (int i = 0; i < n; ++i) {
    names.append(feature_name(fp, i));
    values.mutable_at(i) = s[i];
    for (int j = 0; j < 6; ++j) Lout.mutable_at(i, j) = L(i, j);
  }
  py::dict out;
  out["names"] = names;
  out["values"] = values;
  out["L"] = Lout;
  out["a_star"] = fm.features.a_star;
  out["z_star"] = fp.z_star;
  return out;
}

py::dict alignment_dict(const HomographyResult& r, double z_star) {
  py::dict out;
  out["ok"] = r.ok;
  out["acquired"] = r.acquired;
  out["verified"] = r.verified;
  out["matched"] = r.matched;
  out["G"] = Eigen::Matrix3d(r.G);
  out["residual"] = r.residual;
  out["overlap"] = r.overlap;
  out["photo"] = std::array<double, 4>{r.photo[0], r.photo[1], r.photo[2], r.photo[3]};
  out["cells_agreeing"] = r.cells_agreeing;
  out["cells_textured"] = r.cells_textured;
  out["cells_occluded"] = r.cells_occluded;
  out["iterations"] = r.iterations;
  // the camera displacement cMc* it implies (translation m, theta-u rad), for a fronto-parallel
  // plane at z_star
  const Pose p = decompose_homography(r.G, z_star);
  out["t"] = Eigen::Vector3d(p.t);
  out["theta_u"] = Eigen::Vector3d(theta_u_from_rotation(p.R));
  return out;
}

// The default's alignment: the taught image's model once, then one frame at a time (the first
// acquired, the next tracked from the last), as the controller does.
class Aligner {
 public:
  Aligner(const Intrinsics& cam, const py::array& desired, double z_star) : cam_(cam), z_star_(z_star), desired_(desired) {
    if (!(z_star > 0) || !std::isfinite(z_star)) throw py::value_error("z_star must be positive");
    model_ = std::make_unique<HomographyModel>(make_homography_model(cam, HomographyParams{}, view_of(desired, &cam), z_star));
    data_ = std::make_unique<HomographyData>(make_homography_data(*model_));
  }
  py::dict align(const py::array& image) {
    HomographyResult r;
    check(align_homography(*model_, *data_, view_of(image, &cam_), &r));
    return alignment_dict(r, z_star_);
  }
  void reset() { data_->valid = false; }
  // the taught view found elsewhere in itself (homography_self_match), and whether that makes the
  // goal ambiguous (the controller then never claims CONVERGED)
  py::dict self_match() {
    Intrinsics c = cam_;
    const HomographyResult r = mark_self_match(*model_, view_of(desired_, &c));
    py::dict out = alignment_dict(r, z_star_);
    out["ambiguous"] = model_->ambiguous;
    out["noise_residual"] = r.noise_residual;
    return out;
  }

 private:
  Intrinsics cam_;
  double z_star_;
  py::array desired_;
  std::unique_ptr<HomographyModel> model_;
  std::unique_ptr<HomographyData> data_;
};

// One servo step of the controller's configured law (phomo-ctl's configuration file, "" for the
// embedded default), taught on `desired`.
class Servo {
 public:
  Servo(const Intrinsics& cam, const py::array& desired, const std::string& config) : cam_(cam) {
    const ControllerConfig c = load_config(config);
    model_ = std::make_unique<ServoModel>(make_servo_model(cam, c.servo, view_of(desired, &cam)));
    data_ = std::make_unique<ServoData>(make_servo_data(*model_));
    method_ = method_name(c.servo.method);
  }
  py::dict step(const py::array& image, double dt) {
    if (dt > 0) data_->dt = dt;
    const StepResult r = servo_step(*model_, *data_, view_of(image, &cam_), nullptr);
    py::dict out;
    out["twist"] = Vector6d(r.twist);
    out["status"] = step_status_name(r.status);
    out["error_norm"] = r.error_norm;
    out["condition"] = r.condition;
    out["estimate"] = Vector6d(r.estimate);
    if (method_ == "homography" || method_ == "patch") out["alignment"] = alignment_dict(r.alignment, model_->config.z_star);
    return out;
  }
  const std::string& method() const { return method_; }

 private:
  Intrinsics cam_;
  std::string method_;
  std::unique_ptr<ServoModel> model_;
  std::unique_ptr<ServoData> data_;
};

}  // namespace

PYBIND11_MODULE(phomo_core, m) {
  m.doc() = "phomo's numerical core: photometric moments, features and their interaction matrices, the plane "
            "homography alignment and the servo step, on numpy images read in place";
  m.attr("__version__") = PHOMO_VERSION;
  py::class_<Intrinsics>(m, "Camera", "pinhole intrinsics: pixel centres at integers, normalized x = (u - cx) / fx")
      .def(py::init([](int width, int height, double fx, double fy, double cx, double cy) {
             Intrinsics k;
             k.width = width;
             k.height = height;
             k.fx = fx;
             k.fy = fy;
             k.cx = cx;
             k.cy = cy;
             if (!k.valid()) throw py::value_error("invalid intrinsics (sizes > 0, focal lengths > 0)");
             return k;
           }),
           py::arg("width"), py::arg("height"), py::arg("fx"), py::arg("fy"), py::arg("cx"), py::arg("cy"))
      .def_static("from_fovy", &intrinsics_from_fovy, py::arg("width"), py::arg("height"), py::arg("fovy_deg"),
                  "MuJoCo's convention: vertical field of view, square pixels, centre ((W-1)/2, (H-1)/2)")
      .def_readonly("width", &Intrinsics::width)
      .def_readonly("height", &Intrinsics::height)
      .def_readonly("fx", &Intrinsics::fx)
      .def_readonly("fy", &Intrinsics::fy)
      .def_readonly("cx", &Intrinsics::cx)
      .def_readonly("cy", &Intrinsics::cy)
      .def("__repr__", [](const Intrinsics& k) {
        return "Camera(" + std::to_string(k.width) + "x" + std::to_string(k.height) + ", fx " + std::to_string(k.fx) +
               ", fy " + std::to_string(k.fy) + ", cx " + std::to_string(k.cx) + ", cy " + std::to_string(k.cy) + ")";
      });
  m.def("moment_index", &moment_index, py::arg("p"), py::arg("q"), "the index of m_pq in moments()'s array");
  const char* wdoc = " weight: none, gauss or quartic (K exp(-a r^2n)); a from `border` (the weight on the inscribed "
                     "border circle, as phomo-moments --border) unless given (a >= 0).";
  m.def("moments", &moments, py::arg("image"), py::arg("camera"), py::arg("weight") = "none", py::arg("K") = 1.0,
        py::arg("a") = -1.0, py::arg("border") = 1e-8, py::arg("order") = 8,
        (std::string("The (weighted) photometric moments m_pq, p + q <= order, normalized coordinates, intensities in "
                     "[0, 1], as phomo-moments.") + wdoc).c_str());
  m.def("moment_interaction", &moment_interaction, py::arg("image"), py::arg("camera"), py::arg("weight") = "none",
        py::arg("K") = 1.0, py::arg("a") = -1.0, py::arg("border") = 1e-8, py::arg("order") = 8,
        py::arg("plane") = std::array<double, 3>{0, 0, 1},
        "The interaction matrix of each moment whose L the moments up to `order` give (orders up to order - 1 "
        "plain, - 3 Gaussian, - 5 quartic; rows by moment_index, columns vx vy vz wx wy wz) for the plane 1/Z = Ax + "
        "By + C, as phomo-moments --interaction.");
  const FeatureParams f0;  // the defaults, as phomo-moments'
  m.def("features", &features, py::arg("image"), py::arg("camera"), py::arg("set") = "6dof", py::arg("desired") = py::none(),
        py::arg("weight") = "none", py::arg("K") = 1.0, py::arg("a") = -1.0, py::arg("border") = 1e-8,
        py::arg("plane") = std::array<double, 3>{0, 0, 1}, py::arg("z_star") = 0.0, py::arg("rs") = f0.rs,
        py::arg("shift_deg") = std::array<double, 2>{f0.d1 * 180.0 / M_PI, f0.d2 * 180.0 / M_PI},
        "The visual features and their L_s, as phomo-moments --features (a* and alpha's branch from `desired`, else "
        "from the image itself): a dict of names, values, L, a_star, z_star.");
  py::class_<Aligner>(m, "Aligner", "the default's dense alignment of the taught image by the plane's homography")
      .def(py::init<const Intrinsics&, const py::array&, double>(), py::arg("camera"), py::arg("desired"),
           py::arg("z_star"))
      .def("align", &Aligner::align, py::arg("image"),
           "one frame: acquired when nothing is tracked, else from the last alignment; a dict (ok, verified, G, t, "
           "theta_u, residual, overlap, photo, cells_*, ...)")
      .def("reset", &Aligner::reset, "forget the last alignment: the next frame is acquired afresh")
      .def("self_match", &Aligner::self_match,
           "the whole search on the taught image itself, away from the goal: a dict as align's (ok: a place "
           "elsewhere that fits, where it is), ambiguous (that place matches too: CONVERGED is never claimed), "
           "noise_residual");
  py::class_<Servo>(m, "Servo", "the controller's law: taught on `desired`, configured by phomo-ctl's file")
      .def(py::init<const Intrinsics&, const py::array&, const std::string&>(), py::arg("camera"), py::arg("desired"),
           py::arg("config") = "")
      .def("step", &Servo::step, py::arg("image"), py::arg("dt") = 0.0,
           "one servo step: a dict (twist [vx vy vz wx wy wz], status, error_norm, condition, estimate, alignment)")
      .def_property_readonly("method", &Servo::method);
}
