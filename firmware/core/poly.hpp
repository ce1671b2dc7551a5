// A small dense bivariate polynomial of fixed maximal total degree, used at model-build
// time to derive interaction matrices mechanically (never in the per-frame path).
#pragma once

#include <cassert>
#include <stdexcept>

namespace phomo {

template <int D>
struct Poly {
  // c[i][j] is the coefficient of x^i y^j; only i + j <= D is used.
  double c[D + 1][D + 1] = {};

  static Poly monomial(int i, int j, double coef = 1.0) {
    Poly r;
    r.at(i, j) = coef;
    return r;
  }
  static Poly constant(double c0) { return monomial(0, 0, c0); }

  double& at(int i, int j) {
    if (i < 0 || j < 0 || i + j > D) throw std::out_of_range("Poly degree exceeded");
    return c[i][j];
  }
  double get(int i, int j) const {
    return (i < 0 || j < 0 || i + j > D) ? 0.0 : c[i][j];
  }
  int degree() const {
    int d = -1;
    for (int i = 0; i <= D; ++i)
      for (int j = 0; i + j <= D; ++j)
        if (c[i][j] != 0.0 && i + j > d) d = i + j;
    return d;
  }

  Poly operator+(const Poly& o) const {
    Poly r;
    for (int i = 0; i <= D; ++i)
      for (int j = 0; i + j <= D; ++j) r.c[i][j] = c[i][j] + o.c[i][j];
    return r;
  }
  Poly operator-(const Poly& o) const { return *this + o * -1.0; }
  Poly operator*(double s) const {
    Poly r;
    for (int i = 0; i <= D; ++i)
      for (int j = 0; i + j <= D; ++j) r.c[i][j] = c[i][j] * s;
    return r;
  }
  Poly operator*(const Poly& o) const {
    Poly r;
    for (int i = 0; i <= D; ++i)
      for (int j = 0; i + j <= D; ++j) {
        if (c[i][j] == 0.0) continue;
        for (int k = 0; k <= D; ++k)
          for (int l = 0; k + l <= D; ++l) {
            if (o.c[k][l] == 0.0) continue;
            r.at(i + k, j + l) += c[i][j] * o.c[k][l];
          }
      }
    return r;
  }
  Poly dx() const {
    Poly r;
    for (int i = 1; i <= D; ++i)
      for (int j = 0; i + j <= D; ++j) r.c[i - 1][j] = i * c[i][j];
    return r;
  }
  Poly dy() const {
    Poly r;
    for (int i = 0; i <= D; ++i)
      for (int j = 1; i + j <= D; ++j) r.c[i][j - 1] = j * c[i][j];
    return r;
  }
  double eval(double x, double y) const {
    double s = 0.0, xi = 1.0;
    for (int i = 0; i <= D; ++i) {
      double yj = 1.0;
      for (int j = 0; i + j <= D; ++j) {
        s += c[i][j] * xi * yj;
        yj *= y;
      }
      xi *= x;
    }
    return s;
  }
};

}  // namespace phomo
