#include "render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

// Static: swept_gen carries its own copy of the implementation.
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#include <stb/stb_image_write.h>

namespace swept::mesh {

Image renderSideBySide(const std::vector<Panel>& panels, int panel_width, int panel_height, const TriangleMesh& fit_to) {
  if (panels.empty()) throw std::invalid_argument("renderSideBySide: expected at least one panel, got none");
  if (panel_width < 8 || panel_height < 8) {
    throw std::invalid_argument("renderSideBySide: expected panels of at least 8x8 pixels, got " +
                                std::to_string(panel_width) + "x" + std::to_string(panel_height));
  }
  if (fit_to.vertices.empty()) throw std::invalid_argument("renderSideBySide: expected a mesh to fit the view to, got one without vertices");
  for (const auto& p : panels)
    if (!p.mesh) throw std::invalid_argument("renderSideBySide: a panel has no mesh");

  // Camera basis: `toward_camera` from the scene to the eye (front right, above; z is up).
  const Eigen::Vector3d toward_camera = Eigen::Vector3d(1.0, -1.3, 0.9).normalized();
  const Eigen::Vector3d right = (-toward_camera).cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d up = right.cross(-toward_camera);
  // Light from above left of the eye, so faces facing the viewer differ by their slope.
  const Eigen::Vector3d light = (toward_camera + 0.6 * up - 0.4 * right).normalized();
  Eigen::AlignedBox2d extent;
  for (const auto& v : fit_to.vertices) extent.extend(Eigen::Vector2d(v.dot(right), v.dot(up)));
  const double half_w = 0.5 * extent.sizes().x(), half_h = 0.5 * extent.sizes().y();
  const Eigen::Vector3d centre = extent.center().x() * right + extent.center().y() * up;
  const double scale = 0.92 * std::min(0.5 * panel_width / std::max(half_w, 1e-9), 0.5 * panel_height / std::max(half_h, 1e-9));

  Image image;
  image.width = panel_width * static_cast<int>(panels.size());
  image.height = panel_height;
  image.rgb.resize(static_cast<size_t>(image.width) * image.height * 3);
  for (size_t i = 0; i < image.rgb.size(); i += 3) std::copy(kBackground.begin(), kBackground.end(), image.rgb.begin() + i);
  std::vector<double> depth(static_cast<size_t>(panel_width) * panel_height);

  for (size_t p = 0; p < panels.size(); ++p) {
    std::fill(depth.begin(), depth.end(), -std::numeric_limits<double>::infinity());
    const TriangleMesh& mesh = *panels[p].mesh;
    const int x_offset = static_cast<int>(p) * panel_width;
    std::vector<Eigen::Vector3d> screen(mesh.vertices.size());  // pixel x, pixel y (down), depth (up is near)
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      const Eigen::Vector3d d = mesh.vertices[v] - centre;
      screen[v] = {0.5 * panel_width + scale * d.dot(right), 0.5 * panel_height - scale * d.dot(up), d.dot(toward_camera)};
    }
    for (const auto& t : mesh.triangles) {
      const Eigen::Vector3d &a = screen[t[0]], &b = screen[t[1]], &c = screen[t[2]];
      const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
      if (std::abs(area) < 1e-12) continue;
      const Eigen::Vector3d normal =
          (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).normalized();
      // Two-sided: a surface seen from inside (a cut by the grid's box) is lit the same way.
      const double shade = 0.22 + 0.78 * std::abs(normal.dot(light));
      Rgb color;
      for (int ch = 0; ch < 3; ++ch) color[ch] = static_cast<uint8_t>(std::min(255.0, panels[p].color[ch] * shade));
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
      const int x1 = std::min(panel_width - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
      const int y1 = std::min(panel_height - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const double px = x + 0.5, py = y + 0.5;
          // Barycentric weights by edge functions, normalized by the signed area (either winding).
          const double wa = ((b.x() - px) * (c.y() - py) - (b.y() - py) * (c.x() - px)) / area;
          const double wb = ((c.x() - px) * (a.y() - py) - (c.y() - py) * (a.x() - px)) / area;
          const double wc = 1 - wa - wb;
          if (wa < 0 || wb < 0 || wc < 0) continue;
          const double z = wa * a.z() + wb * b.z() + wc * c.z();
          double& zbuf = depth[static_cast<size_t>(y) * panel_width + x];
          if (z <= zbuf) continue;
          zbuf = z;
          uint8_t* pixel = &image.rgb[(static_cast<size_t>(y) * image.width + x_offset + x) * 3];
          std::copy(color.begin(), color.end(), pixel);
        }
      }
    }
  }
  return image;
}

void writePng(const Image& image, const std::string& path) {
  if (!stbi_write_png(path.c_str(), image.width, image.height, 3, image.rgb.data(), image.width * 3)) {
    throw std::runtime_error("cannot write PNG '" + path + "'");
  }
}

}  // namespace swept::mesh
