# Turns kernels/*.cl into one generated C++ source: wmscene::ocl::embedded_kernel(name).
# The step depends on the .cl files, so editing a kernel rebuilds the library.
function(wmscene_embed_kernels target dir)
  file(GLOB cl_files CONFIGURE_DEPENDS ${dir}/*.cl)
  set(out ${CMAKE_BINARY_DIR}/generated/embedded_kernels.cpp)
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DOUT=${out} -DDIR=${dir} -P ${CMAKE_SOURCE_DIR}/cmake/embed_kernels_script.cmake
    DEPENDS ${cl_files} ${CMAKE_SOURCE_DIR}/cmake/embed_kernels_script.cmake
    COMMENT "Embedding OpenCL kernels")
  target_sources(${target} PRIVATE ${out})
endfunction()
