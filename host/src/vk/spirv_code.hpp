#pragma once
// A SPIR-V module embedded at build time (cmake/SweptShaders.cmake).
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace swept::vk {

struct SpirvCode {
  const uint32_t* words = nullptr;
  size_t word_count = 0;
};

/// The engine's shaders (shaders/*.comp), by variant name. Throws std::logic_error when unknown.
SpirvCode engineShader(std::string_view name);

}  // namespace swept::vk
