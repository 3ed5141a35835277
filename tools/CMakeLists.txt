add_executable(swept-demo demo/main.cpp)
target_link_libraries(swept-demo PRIVATE swept_core CLI11::CLI11)
