// phomo-tune: shift-angle maps and choices for the 6-DOF features on a desired image
// (thesis 2.4.3): responsiveness against D1, orthogonality against D2, and 1/cond(L_s)
// over (D1, D2); writes tune.json and the curves as CSV (`phomo-plot tune DIR` draws the figures).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "camera_file.hpp"
#include "atomic_file.hpp"
#include "cli.hpp"
#include "image_file.hpp"
#include "moment_features.hpp"
#include "tune.hpp"

using namespace phomo;

static const char* kUsage =
    "phomo-tune DESIRED.png --camera CAM.yml [--weight none|gauss|quartic] [--a A | --border W] [--K K] "
    "[--rs 1|2|3] [--zstar Z] [--step DEG] --out DIR";

int main(int argc, char** argv) {
  return cli::run("phomo-tune", kUsage, [&]() {
    cli::Parser p("phomo-tune", kUsage,
                  "The shift-angle criteria of the 6-DOF features on a desired image (thesis 4.4: responsiveness,\n"
                  "orthogonality, conditioning of L_s over a grid of angles), their figures' data and the choice,\n"
                  "written to DIR (tune.json, *.csv), built aside and renamed.");
    cli::WeightArgs wargs;
    std::string desired_path, camera_path, out_dir;
    FeatureParams fp;
    double step = 1.0;
    p.app.add_option("DESIRED", desired_path, "the desired image (PNG, PGM)")->required();
    p.option("--camera", camera_path, "its camera file")->type_name("CAM.yml")->required();
    wargs.add_to(p);
    p.custom("--rs", "1|2|3", "the rotation features' family (thesis 4.3.2)", [&](const std::string& f, const std::string& v) {
      fp.rs = cli::to_int(f, v);
      if (fp.rs < 1 || fp.rs > 3) throw cli::UsageError("--rs must be 1, 2 or 3");
    }, std::to_string(fp.rs));
    p.custom("--zstar", "Z", "the desired depth Z* (m)", [&](const std::string& f, const std::string& v) {
      fp.z_star = cli::to_double(f, v);
      if (!(fp.z_star > 0)) throw cli::UsageError("--zstar must be positive");
    }, cli::Parser::number(fp.z_star));
    p.custom("--step", "DEG", "grid step of both angles (degrees; must divide 360)", [&](const std::string& f, const std::string& v) {
      step = cli::to_double(f, v);
      if (!(step > 0) || std::fmod(360.0, step) != 0.0) throw cli::UsageError("--step must divide 360");
    }, "1");
    p.option("--out", out_dir, "the output directory")->type_name("DIR")->required();
    if (!p.parse(argc, argv)) return 0;
    if (desired_path.empty()) throw cli::UsageError("missing DESIRED image");
    if (camera_path.empty()) throw cli::UsageError("missing --camera CAM.yml");
    if (out_dir.empty()) throw cli::UsageError("missing --out DIR");
    const Calibration cal = load_calibration(camera_path);  // with a lens: undistorted by the controller's maps
    const Intrinsics cam = cal.camera;
    Undistorter undistort(cal);
    const LoadedImage img = load_gray_image(desired_path);
    if (img.mat.cols != cam.width || img.mat.rows != cam.height)
      throw std::runtime_error(desired_path + ": image size does not match " + camera_path);
    const Weight weight = wargs.resolve(cam);

    MomentFeatureModel model = make_moment_feature_model(cam, weight, fp);
    MomentFeatureData d = make_moment_feature_data(model);
    compute_moments(model.moments, d.moments, undistort(img.view()));
    if (!(d.moments.m[0] > 0)) throw std::runtime_error(desired_path + ": black image, m00 = 0");
    model.features.a_star = d.moments.m[0];
    evaluate_interaction(model.interaction, d.moments.m.data(), Plane::parallel(fp.z_star), d.Lm.data());
    const int steps = static_cast<int>(std::lround(360.0 / step));
    std::fprintf(stderr, "phomo-tune: %d x %d grid (%g deg)...\n", steps, steps, step);
    const TuneResult t = tune_shift_angles(model.features, d.moments.m.data(), d.Lm.data(), steps);

    nlohmann::ordered_json out;
    // the whole directory is built aside and renamed: a killed run leaves the old one whole
    write_directory_atomically(out_dir, [&](const std::string& dir) {
      auto deg = [&](int i) { return i * t.step_deg; };
      {
        std::ofstream c(dir + "/responsiveness.csv");
        c << "d1_deg,F1\n";
        for (int i = 0; i < steps; ++i) c << deg(i) << "," << t.responsiveness[i] << "\n";
        std::ofstream o(dir + "/orthogonality.csv");
        o << "d2_deg,F2\n";
        for (int i = 0; i < steps; ++i) o << deg(i) << "," << t.orthogonality[i] << "\n";
        std::ofstream j(dir + "/conditioning.csv");
        j << "# rows: d1 = 0.." << 360 - step << " deg, columns: d2; values 1/cond(L_s)\n";
        for (int i = 0; i < steps; ++i) {
          for (int k = 0; k < steps; ++k) j << (k ? "," : "") << t.inv_condition[static_cast<std::size_t>(i) * steps + k];
          j << "\n";
        }
      }
      out["desired"] = desired_path;
      out["weight"] = {{"kind", weight_name(weight.kind)}, {"K", weight.K}, {"a", weight.a}};
      out["rs"] = fp.rs;
      out["z_star"] = fp.z_star;
      out["step_deg"] = t.step_deg;
      std::vector<double> maxima, zeros;
      for (int i : t.responsiveness_maxima) maxima.push_back(deg(i));
      for (int z : t.orthogonal_zeros) zeros.push_back(deg(z));
      out["criteria"] = {
          {"responsiveness", {{"d1_deg", deg(t.d1_responsive)}, {"maxima_deg", maxima}}},
          {"orthogonality", {{"d1_deg", deg(t.d1_responsive)}, {"d2_deg", deg(t.d2_orthogonal)}, {"zeros_deg", zeros},
                             {"condition", t.condition_orthogonal}}},
          {"conditioning", {{"d1_deg", deg(t.d1_joint)}, {"d2_deg", deg(t.d2_joint)}, {"condition", t.condition_joint}}},
          {"default", {{"d1_deg", 0.0}, {"d2_deg", 90.0}, {"condition", t.condition_default}}}};
      out["files"] = {"responsiveness.csv", "orthogonality.csv", "conditioning.csv"};
      out["figures"] = "phomo-plot tune DIR draws responsiveness.png, orthogonality.png, conditioning.png";
      std::ofstream(dir + "/tune.json") << out.dump(2) << "\n";
    });
    std::printf("%s\n", out["criteria"].dump(2).c_str());
    return 0;
  });
}
