# swept_proto: the C types and topic descriptors idlc generates from swept.idl at build time.
# idlc_generate makes an INTERFACE library whose sources would be compiled into every consumer
# (duplicate symbols once two of them meet in one executable); wrapping it in a static library
# compiles them once.
idlc_generate(TARGET swept_proto_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/swept.idl DEFAULT_EXTENSIBILITY final)
add_library(swept_proto STATIC)
target_link_libraries(swept_proto PRIVATE swept_proto_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(swept_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(swept_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
