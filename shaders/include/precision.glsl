// Number types of one shader variant, chosen by -D at build time (one source, several variants):
//   (no define)              fp32 weights and activations, fp32 arithmetic
//   STORE_F16                fp16 weights and activations in memory, fp32 multiply-add
//                            (needs storageBuffer16BitAccess)
//   STORE_F16 ARITH_F16      fp16 storage and fp16 multiply-add (needs shaderFloat16 too)
// Bias, point/motion parts, the residual sum and the output layer always run in fp32: they are a
// small share of the flops and keep the fp16 error to the large matrix products.
// So does a bound-input network's b (bound_input.glsl): stored, normalized and multiplied in fp32.
#ifdef STORE_F16
#extension GL_EXT_shader_16bit_storage : require
#extension GL_EXT_shader_explicit_arithmetic_types_float16 : require
#define store_t float16_t
#else
#define store_t float
#endif

#ifdef ARITH_F16
#ifndef STORE_F16
#error ARITH_F16 needs STORE_F16
#endif
#define acc_t float16_t
#else
#define acc_t float
#endif
