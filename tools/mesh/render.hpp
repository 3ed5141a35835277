#pragma once
// A small CPU rasterizer for pictures of swept volumes (the paper's Fig. 4/5 side by side):
// orthographic 3/4 view, z-buffer, two-sided Lambert shading. Hand-written: no Debian package
// renders offscreen without a GPU or a display except the heavyweight VTK/OSMesa stack, and
// flat-shaded triangles with a depth buffer are a page of code. PNG through stb_image_write.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "swept/geometry.hpp"

namespace swept::mesh {

using Rgb = std::array<uint8_t, 3>;
inline constexpr Rgb kTruthGrey{175, 175, 175};
inline constexpr Rgb kNetworkRed{215, 45, 40};
inline constexpr Rgb kBackground{255, 255, 255};

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  ///< width * height * 3, rows top to bottom
};

struct Panel {
  const TriangleMesh* mesh = nullptr;
  Rgb color{};
};

/// Renders each panel's mesh into its own panel_width x panel_height tile, left to right, all
/// with the same camera: the fixed 3/4 direction (front right, above), centred and scaled so the
/// projection of `fit_to`'s vertices fills the tile (parts of other meshes beyond it are cut).
/// Throws std::invalid_argument for a tile under 8 pixels, no panels, a null mesh or a `fit_to`
/// without vertices.
Image renderSideBySide(const std::vector<Panel>& panels, int panel_width, int panel_height, const TriangleMesh& fit_to);

/// Throws std::runtime_error naming the file when it cannot be written.
void writePng(const Image& image, const std::string& path);

}  // namespace swept::mesh
