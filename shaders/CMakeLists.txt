# The engine's compute shaders, compiled at build time and embedded (cmake/SweptShaders.cmake).
# Variant names: <shader>_<storage/arithmetic>[_sg]; f32 = fp32, f16s = fp16 storage with fp32
# arithmetic, f16 = fp16 storage and arithmetic; _sg = subgroup arithmetic.
include(${PROJECT_SOURCE_DIR}/cmake/SweptShaders.cmake)
set(d ${CMAKE_CURRENT_SOURCE_DIR})
swept_embed_shaders(swept_vk_shaders FUNCTION engineShader VARIANTS
  "prepare_points|${d}/prepare_points.comp"
  "prepare_motions|${d}/prepare_motions.comp"
  "init_rows_f32|${d}/init_rows.comp"
  "init_rows_f16s|${d}/init_rows.comp|STORE_F16"
  "block_f32|${d}/block.comp"
  "block_f16s|${d}/block.comp|STORE_F16"
  "block_f16|${d}/block.comp|STORE_F16|ARITH_F16"
  "block_coopmat|${d}/block_coopmat.comp"
  "output_f32|${d}/output.comp"
  "output_f32_sg|${d}/output.comp|SUBGROUP_ARITHMETIC"
  "output_f16s|${d}/output.comp|STORE_F16"
  "output_f16s_sg|${d}/output.comp|STORE_F16|SUBGROUP_ARITHMETIC"
  "reduce_min|${d}/reduce_min.comp"
  "reduce_min_sg|${d}/reduce_min.comp|SUBGROUP_ARITHMETIC"
  "cull_flags|${d}/cull_flags.comp"
  "cull_flags_bound|${d}/cull_flags.comp|BOUND_VALUE"
  "cull_scan|${d}/cull_scan.comp"
  "cull_scatter|${d}/cull_scatter.comp")
