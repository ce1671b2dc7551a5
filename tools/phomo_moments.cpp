// phomo-moments: raw (weighted) photometric moments of one image and, on request, their
// interaction matrices, as JSON.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "camera_file.hpp"
#include "cli.hpp"
#include "image_file.hpp"
#include "interaction.hpp"
#include "moments.hpp"
#include "moment_features.hpp"

using namespace phomo;

static const char* kUsage =
    "phomo-moments IMAGE --camera CAM.yml [--weight none|gauss|quartic] [--a A | --border W] "
    "[--K K] [--order N] [--plane A,B,C | --depth Z] [--roi U0,V0,U1,V1] [--interaction] "
    "[--features 4dof|6dof [--rs 1|2|3] [--shift D1,D2] [--desired DESIRED.png] [--zstar Z]] [--json]";

static std::string moment_name(int idx) {
  int p, q;
  moment_pq(idx, &p, &q);
  return "m" + std::to_string(p) + std::to_string(q);
}

int main(int argc, char** argv) {
  return cli::run("phomo-moments", kUsage, [&]() {
    cli::Parser p("phomo-moments", kUsage,
                  "Photometric moments of one image (thesis 3.1, 4.10), optionally their interaction matrices for a\n"
                  "plane and the 4- or 6-DOF features with L_s. Normalized image coordinates; intensities in [0, 1].");
    std::string image_path, camera_path;
    cli::WeightArgs wargs;
    bool plane_given = false, depth_given = false, interaction = false;
    bool json = false;
    int order = 8;
    Plane plane = Plane::parallel(1.0);
    Roi roi;
    bool roi_given = false;
    std::string feature_set, desired_path;
    FeatureParams fp;
    bool zstar_given = false;
    p.app.add_option("IMAGE", image_path, "the image (PNG, PGM, any depth; colour is converted to gray)")->required();
    p.option("--camera", camera_path, "its camera file (OpenCV calibration YAML/XML or ROS camera_info)")
        ->type_name("CAM.yml")
        ->required();
    wargs.add_to(p);
    p.option("--order", order, "highest moment order p + q (0.." + std::to_string(kMaxOrder) + ")");
    p.custom("--plane", "A,B,C", "the target plane 1/Z = Ax + By + C for --interaction (1/m)",
             [&](const std::string& f, const std::string& v) {
               const auto x = cli::to_doubles(f, v, 3);
               plane = Plane{x[0], x[1], x[2]};
               plane_given = true;
             }, "0,0,1");
    p.custom("--depth", "Z", "a fronto-parallel plane at depth Z (m), instead of --plane",
             [&](const std::string& f, const std::string& v) {
               const double z = cli::to_double(f, v);
               if (!(z > 0) || !std::isfinite(z)) throw cli::UsageError("--depth must be positive");
               plane = Plane::parallel(z);
               depth_given = true;
             });
    p.custom("--roi", "U0,V0,U1,V1", "a window [U0,U1) x [V0,V1) in pixels (default: the whole image)",
             [&](const std::string& f, const std::string& v) {
               const auto x = cli::to_doubles(f, v, 4);
               for (double c : x)
                 if (c != std::floor(c)) throw cli::UsageError("--roi takes integer pixel bounds");
               roi = Roi{static_cast<int>(x[0]), static_cast<int>(x[1]), static_cast<int>(x[2]), static_cast<int>(x[3])};
               roi_given = true;
             });
    p.flag("--interaction", interaction, "also the interaction matrix of each moment (rows vx vy vz wx wy wz)");
    p.custom("--features", "4dof|6dof", "also the visual features and their 6 x 6 (or 4 x 6) L_s",
             [&](const std::string&, const std::string& v) {
               feature_set = v;
               if (v == "4dof") fp.set = FeatureSet::dof4;
               else if (v == "6dof") fp.set = FeatureSet::dof6;
               else throw cli::UsageError("--features must be 4dof or 6dof");
             });
    p.custom("--rs", "1|2|3", "6dof: the rotation features' family (thesis 4.3.2)",
             [&](const std::string& f, const std::string& v) {
               fp.rs = cli::to_int(f, v);
               if (fp.rs < 1 || fp.rs > 3) throw cli::UsageError("--rs must be 1, 2 or 3");
             }, std::to_string(fp.rs));
    p.custom("--shift", "D1,D2", "6dof: the shift angles (degrees)",
             [&](const std::string& f, const std::string& v) {
               const auto x = cli::to_doubles(f, v, 2);
               fp.d1 = x[0] * M_PI / 180.0;
               fp.d2 = x[1] * M_PI / 180.0;
             }, cli::Parser::number(fp.d1 * 180 / M_PI) + "," + cli::Parser::number(fp.d2 * 180 / M_PI));
    p.option("--desired", desired_path, "features: the desired image that sets a* (default: IMAGE itself)")->type_name("FILE");
    p.custom("--zstar", "Z", "features: the desired depth Z* (m); default 1/C of the plane",
             [&](const std::string& f, const std::string& v) {
               fp.z_star = cli::to_double(f, v);
               if (!(fp.z_star > 0) || !std::isfinite(fp.z_star)) throw cli::UsageError("--zstar must be positive");
               zstar_given = true;
             });
    p.flag("--json", json, "print JSON ({\"moments\": {...}, \"features\", \"L\"}) instead of text");
    if (!p.parse(argc, argv)) return 0;
    if (image_path.empty()) throw cli::UsageError("missing IMAGE");
    if (camera_path.empty()) throw cli::UsageError("missing --camera CAM.yml");
    if (plane_given && depth_given) throw cli::UsageError("give --plane or --depth, not both");
    if (order < 0 || order > kMaxOrder)
      throw cli::UsageError("--order must be in [0, " + std::to_string(kMaxOrder) + "]");

    // a calibration with distortion: the images undistorted to its K by the controller's maps
    const Calibration cal = load_calibration(camera_path);
    const Intrinsics cam = cal.camera;
    Undistorter undistort(cal), undistort_desired(cal);
    const LoadedImage img = load_gray_image(image_path);
    if (img.mat.cols != cam.width || img.mat.rows != cam.height)
      throw std::runtime_error(image_path + ": image is " + std::to_string(img.mat.cols) + "x" +
                               std::to_string(img.mat.rows) + " but " + camera_path + " is " +
                               std::to_string(cam.width) + "x" + std::to_string(cam.height));
    const Weight weight = wargs.resolve(cam);

    const MomentModel model = make_moment_model(cam, weight, order);
    MomentData data = make_moment_data(model);
    if (!roi_given) roi = Roi{0, 0, cam.width, cam.height};
    const ImageView image = undistort(img.view());
    const MomentStatus st = compute_moments_roi(model, data, image, roi);
    if (st != MomentStatus::ok) throw std::runtime_error(moment_status_name(st));

    nlohmann::ordered_json out;
    out["image"] = image_path;
    out["width"] = cam.width;
    out["height"] = cam.height;
    out["weight"] = {{"kind", weight_name(weight.kind)}, {"K", weight.K}, {"a", weight.a}};
    out["order"] = order;
    out["roi"] = {roi.u0, roi.v0, roi.u1, roi.v1};
    out["undistorted"] = undistort.active();  // the calibration's lens removed before the moments
    nlohmann::ordered_json mj = nlohmann::ordered_json::object();
    for (int i = 0; i < moment_count(order); ++i) mj[moment_name(i)] = data.m[i];
    out["moments"] = mj;
    if (interaction) {
      const InteractionModel im = make_interaction_model(weight, order);
      std::vector<double> L(im.l_count() * 6);
      evaluate_interaction(im, data.m.data(), plane, L.data());
      out["plane"] = {plane.A, plane.B, plane.C};
      out["columns"] = {"vx", "vy", "vz", "wx", "wy", "wz"};
      nlohmann::ordered_json lj = nlohmann::ordered_json::object();
      for (int i = 0; i < im.l_count(); ++i)
        lj[moment_name(i)] = std::vector<double>(L.begin() + 6 * i, L.begin() + 6 * i + 6);
      out["L_moments"] = lj;
    }
    if (!feature_set.empty()) {
      // Features need L of the order <= 3 moments: their own moment model, whatever --order says.
      if (!zstar_given && depth_given) fp.z_star = 1.0 / plane.C;
      MomentFeatureModel fm = make_moment_feature_model(cam, weight, fp);
      MomentFeatureData fd = make_moment_feature_data(fm);
      const ImageView target = image;
      double a_star;
      if (!desired_path.empty()) {
        const LoadedImage des = load_gray_image(desired_path);
        if (des.mat.cols != cam.width || des.mat.rows != cam.height)
          throw std::runtime_error(desired_path + ": desired image size does not match the camera");
        if (compute_moments(fm.moments, fd.moments, undistort_desired(des.view())) != MomentStatus::ok)
          throw std::runtime_error(desired_path + ": cannot compute moments");
        a_star = fd.moments.m[0];
        // alpha on the controller's branch: the value nearest the desired image's alpha*
        // (make_servo_model), not the principal value whose cut is at +-90 deg
        if (!(a_star > 0)) throw std::runtime_error("the (desired) image is black: m00 = 0");
        fm.features.a_star = a_star;
        FeatureVector sd;
        FeatureMatrix Ld;
        moment_features(fm, fd, undistort_desired(des.view()), plane, &sd, &Ld);
        fm.features.alpha_ref = sd[alpha_index(fm.features)];
      } else {
        compute_moments(fm.moments, fd.moments, target);
        a_star = fd.moments.m[0];
      }
      if (!(a_star > 0)) throw std::runtime_error("the (desired) image is black: m00 = 0");
      fm.features.a_star = a_star;
      FeatureVector s;
      FeatureMatrix L;
      moment_features(fm, fd, target, plane, &s, &L);
      nlohmann::ordered_json names = nlohmann::ordered_json::array(), values = nlohmann::ordered_json::array(),
                             rows = nlohmann::ordered_json::array();
      for (int i = 0; i < fp.size(); ++i) {
        names.push_back(feature_name(fp, i));
        values.push_back(s[i]);
        std::vector<double> r(6);
        for (int j = 0; j < 6; ++j) r[j] = L(i, j);
        rows.push_back(r);
      }
      out["features"] = {{"names", names}, {"values", values}, {"a_star", a_star}, {"z_star", fp.z_star},
                         {"shift_deg", {fp.d1 * 180.0 / M_PI, fp.d2 * 180.0 / M_PI}}, {"rs", fp.rs},
                         // the branch alpha is reported on: nearest the desired image's alpha* (the
                         // controller's), or the principal value in (-90, 90] deg without --desired
                         {"alpha_ref", std::isfinite(fm.features.alpha_ref) ? nlohmann::ordered_json(fm.features.alpha_ref)
                                                                            : nlohmann::ordered_json(nullptr)}};
      out["plane"] = {plane.A, plane.B, plane.C};
      out["L"] = rows;
    }
    if (json) {
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      std::printf("%s: %dx%d, weight %s (K %g, a %g), order %d\n", image_path.c_str(), cam.width,
                  cam.height, weight_name(weight.kind), weight.K, weight.a, order);
      for (auto& [k, v] : out["moments"].items())
        std::printf("  %-4s % .12e\n", k.c_str(), v.get<double>());
      if (out.contains("features")) {
        const auto& f = out["features"];
        for (std::size_t i = 0; i < f["names"].size(); ++i) {
          std::printf("  %-7s % .9e   L:", f["names"][i].get<std::string>().c_str(), f["values"][i].get<double>());
          for (double x : out["L"][i]) std::printf(" % .5e", x);
          std::printf("\n");
        }
      }
      if (interaction)
        for (auto& [k, v] : out["L_moments"].items()) {
          std::printf("  L_%-4s", k.c_str());
          for (double x : v) std::printf(" % .6e", x);
          std::printf("\n");
        }
    }
    return 0;
  });
}
