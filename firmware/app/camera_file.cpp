#include "camera_file.hpp"

#include "atomic_file.hpp"

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>
#include <tinyxml2.h>
#include <yaml-cpp/yaml.h>

namespace phomo {

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

struct Raw {
  int width = 0, height = 0;
  std::vector<double> K, dist;
};

// A matrix as OpenCV writes it (!!opencv-matrix {rows, cols, dt, data}) or as ROS does
// ({rows, cols, data}): its data, row-major.
std::vector<double> matrix_data(const YAML::Node& n, const std::string& path, const std::string& key) {
  if (n.IsSequence()) return n.as<std::vector<double>>();
  if (!n.IsMap() || !n["data"]) fail(path, key + " is not a matrix (rows, cols, data)");
  return n["data"].as<std::vector<double>>();
}

// One reader for both YAML dialects, with yaml-cpp: OpenCV's calibration files
// ("%YAML:1.0", read without that line, which is not YAML 1.2) and ROS camera_info
// (camera_calibration_parsers: distortion_model too; rectification and projection ignored).
Raw read_yaml(const std::string& path, std::string text) {
  if (text.rfind("%YAML:", 0) == 0) text = "\n" + text.substr(text.find('\n') == std::string::npos ? text.size() : text.find('\n') + 1);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(path, std::string("not a readable OpenCV calibration or ROS camera_info YAML file (") + e.what() + ")");
  }
  Raw r;
  try {
    if (!root.IsMap()) fail(path, "not a camera file (a mapping with image_width, image_height, camera_matrix)");
    {
      std::vector<std::string> seen;
      for (auto it = root.begin(); it != root.end(); ++it) {
        const std::string k = it->first.Scalar();
        for (const std::string& s : seen)
          if (s == k) fail(path, k + " given twice (a duplicate key: which one was meant?)");
        seen.push_back(k);
      }
    }
    if (!root["image_width"]) fail(path, "missing image_width");
    if (!root["image_height"]) fail(path, "missing image_height");
    if (!root["camera_matrix"]) fail(path, "missing camera_matrix");
    const auto integer = [&](const char* key) {
      int v = 0;
      if (!YAML::convert<int>::decode(root[key], v)) fail(path, std::string("wrong type: ") + key + " is not an integer");
      return v;
    };
    r.width = integer("image_width");
    r.height = integer("image_height");
    const YAML::Node K = root["camera_matrix"];
    if (K.IsMap() && ((K["rows"] && K["rows"].as<int>() != 3) || (K["cols"] && K["cols"].as<int>() != 3)))
      fail(path, "camera_matrix must be 3x3");
    r.K = matrix_data(K, path, "camera_matrix");
    if (r.K.size() != 9) fail(path, "camera_matrix must be 3x3 (9 values in data)");
    if (const YAML::Node d = root["distortion_coefficients"]; d && !d.IsNull()) r.dist = matrix_data(d, path, "distortion_coefficients");
    if (const YAML::Node m = root["distortion_model"]; m && !r.dist.empty()) {
      const std::string model = m.as<std::string>();
      if (model != "plumb_bob" && model != "rational_polynomial")
        fail(path, "distortion_model " + model + " is not supported (plumb_bob, rational_polynomial)");
    }
  } catch (const YAML::Exception& e) {
    fail(path, std::string("wrong type in a camera file field (") + e.what() + ")");
  }
  return r;
}


// OpenCV's calibration XML (FileStorage's other format), with tinyxml2: <opencv_storage>
// with image_width, image_height and opencv-matrix elements {rows, cols, dt, data}.
Raw read_xml(const std::string& path, const std::string& text) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(text.c_str(), text.size()) != tinyxml2::XML_SUCCESS)
    fail(path, std::string("not a readable XML file (") + doc.ErrorStr() + ")");
  const tinyxml2::XMLElement* root = doc.FirstChildElement("opencv_storage");
  if (!root) fail(path, "not an OpenCV calibration XML file (no <opencv_storage>)");
  for (const tinyxml2::XMLElement* e = root->FirstChildElement(); e; e = e->NextSiblingElement())
    for (const tinyxml2::XMLElement* f = e->NextSiblingElement(); f; f = f->NextSiblingElement())
      if (std::string(e->Name()) == f->Name())
        fail(path, std::string(e->Name()) + " given twice (a duplicate element: which one was meant?)");
  const auto numbers = [&](const tinyxml2::XMLElement* e, const std::string& key) {
    std::vector<double> v;
    const char* t = e && e->GetText() ? e->GetText() : "";
    char* end = nullptr;
    for (double x = std::strtod(t, &end); end != t; x = std::strtod(t, &end)) {
      v.push_back(x);
      t = end;
    }
    while (*t == ' ' || *t == '\n' || *t == '\t' || *t == '\r') ++t;
    if (*t != '\0') fail(path, "wrong type in " + key + " (not a number: '" + std::string(t).substr(0, 20) + "')");
    return v;
  };
  Raw r;
  const auto integer = [&](const char* key) {
    const tinyxml2::XMLElement* e = root->FirstChildElement(key);
    if (!e) fail(path, std::string("missing ") + key);
    const std::vector<double> v = numbers(e, key);
    if (v.size() != 1 || v[0] != std::floor(v[0])) fail(path, std::string("wrong type: ") + key + " is not an integer");
    return static_cast<int>(v[0]);
  };
  r.width = integer("image_width");
  r.height = integer("image_height");
  const tinyxml2::XMLElement* K = root->FirstChildElement("camera_matrix");
  if (!K) fail(path, "missing camera_matrix");
  r.K = numbers(K->FirstChildElement("data"), "camera_matrix");
  if (r.K.size() != 9) fail(path, "camera_matrix must be 3x3 (9 values in data)");
  if (const tinyxml2::XMLElement* d = root->FirstChildElement("distortion_coefficients"))
    r.dist = numbers(d->FirstChildElement("data"), "distortion_coefficients");
  return r;
}

void maps_of(const Calibration& c, std::vector<float>* mx, std::vector<float>* my) {
  const std::size_t n = static_cast<std::size_t>(c.camera.width) * c.camera.height;
  mx->resize(n);
  my->resize(n);
  undistort_maps(c.camera, c.distortion.data(), static_cast<int>(c.distortion.size()), mx->data(), my->data());
}

}  // namespace

bool Calibration::distorted() const {
  for (double d : distortion)
    if (d != 0.0) return true;
  return false;
}

Calibration load_calibration(const std::string& path) {
  const std::string text = read_bounded(path, kMaxSettingsFile, "camera file");
  const bool xml = text.rfind("<?xml", 0) == 0 || text.rfind("<opencv_storage", 0) == 0;
  const Raw r = xml ? read_xml(path, text) : read_yaml(path, text);
  Intrinsics k;
  k.width = r.width;
  k.height = r.height;
  k.fx = r.K[0];
  k.fy = r.K[4];
  k.cx = r.K[2];
  k.cy = r.K[5];
  if (r.K[1] != 0.0) fail(path, "skewed camera_matrix is not supported");
  if (r.K[3] != 0.0 || r.K[6] != 0.0 || r.K[7] != 0.0 || r.K[8] != 1.0) fail(path, "camera_matrix is not [fx 0 cx; 0 fy cy; 0 0 1]");
  if (!k.valid() || !std::isfinite(k.fx) || !std::isfinite(k.fy) || !std::isfinite(k.cx) || !std::isfinite(k.cy))
    fail(path, "image size and focal lengths must be positive and finite");
  if (k.width < 8 || k.height < 8 || k.width > 16384 || k.height > 16384)
    fail(path, "image size " + std::to_string(k.width) + " x " + std::to_string(k.height) +
                   " is not a camera's (8 to 16384 pixels a side)");
  // a lens sees between 1 and 170 degrees across: fx within [0.044, 57] image widths
  const auto sane_focal = [](double f, int side) { return f >= 0.044 * side && f <= 57.3 * side; };
  if (!sane_focal(k.fx, k.width) || !sane_focal(k.fy, k.height))
    fail(path, "focal lengths fx " + std::to_string(k.fx) + ", fy " + std::to_string(k.fy) +
                   " (pixels) are no lens's for a " + std::to_string(k.width) + " x " + std::to_string(k.height) +
                   " image (a field of view between 1 and 170 degrees: fx in [0.044, 57] widths)");
  if (!(k.cx >= 0 && k.cx <= k.width && k.cy >= 0 && k.cy <= k.height))
    fail(path, "principal point (" + std::to_string(k.cx) + ", " + std::to_string(k.cy) + ") outside the " +
                   std::to_string(k.width) + " x " + std::to_string(k.height) + " image");
  Calibration c;
  c.camera = k;
  c.distortion = r.dist;
  for (double d : c.distortion)
    if (!std::isfinite(d)) fail(path, "distortion_coefficients must be finite");
  if (c.distorted()) {
    const std::size_t n = c.distortion.size();
    if (n != 4 && n != 5 && n != 8)
      fail(path, "distortion_coefficients: " + std::to_string(n) +
                     " values (4 or 5: k1 k2 p1 p2 [k3]; 8: rational k1 k2 p1 p2 k3 k4 k5 k6)");
    // the model must map the image one to one: a wild coefficient folds it back on itself
    // (source x not increasing along a row, or y down a column)
    std::vector<float> mx, my;
    maps_of(c, &mx, &my);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
        if ((u > 0 && !(mx[i] > mx[i - 1])) || (v > 0 && !(my[i] > my[i - k.width])))
          fail(path, "distortion_coefficients fold the image over itself (at pixel " + std::to_string(u) + ", " +
                         std::to_string(v) + "): not a lens");
      }
  }
  return c;
}

Intrinsics load_camera_file(const std::string& path) {
  const Calibration c = load_calibration(path);
  if (c.distorted())
    fail(path, "non-zero distortion_coefficients: this tool needs an undistorted image (phomo-ctl undistorts itself)");
  return c.camera;
}

Undistorter::Undistorter(const Calibration& c) {
  if (c.distorted()) {
    model_ = undistort_model(c);
    data_ = make_remap_data(model_);
  }
}

ImageView Undistorter::operator()(const ImageView& image) {
  if (!active()) return image;
  ImageView out;
  if (!remap(model_, data_, image, &out))
    throw std::runtime_error("the image (" + std::to_string(image.width) + " x " + std::to_string(image.height) +
                             ") does not match the calibration it is undistorted with");
  return out;
}

RemapModel undistort_model(const Calibration& c) {
  std::vector<float> mx, my;
  maps_of(c, &mx, &my);
  return make_remap_model(c.camera.width, c.camera.height, mx.data(), my.data());
}

// The file OpenCV's FileStorage writes for a calibration (and reads back, as phomo does).
void save_camera_file(const std::string& path, const Intrinsics& k, const std::vector<double>& distortion) {
  const std::vector<double> d = distortion.empty() ? std::vector<double>(5, 0.0) : distortion;
  auto list = [](const std::vector<double>& v) {
    std::string s;
    char b[40];
    for (std::size_t i = 0; i < v.size(); ++i) {
      std::snprintf(b, sizeof b, "%.17g", v[i]);
      s += (i ? ", " : "") + std::string(b);
    }
    return s;
  };
  std::ofstream f(path);
  f << "%YAML:1.0\n---\nimage_width: " << k.width << "\nimage_height: " << k.height
    << "\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ "
    << list({k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1}) << " ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: "
    << d.size() << "\n   dt: d\n   data: [ " << list(d) << " ]\n";
  f.close();
  if (!f) throw std::runtime_error(path + ": cannot write camera file");
}

}  // namespace phomo
