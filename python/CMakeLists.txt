# The Python module flexid (docs/python.md): the pybind11 extension _flexid (src/) and the pure
# Python package flexid/ around it, assembled in ${CMAKE_CURRENT_BINARY_DIR}/flexid so that
# PYTHONPATH=build/python imports it from the build tree, and installed by `cmake --install` into
# PREFIX/lib/pythonX.Y/site-packages/flexid.
# Python3 and pybind11 are found by the top-level CMakeLists.txt.

file(GLOB python_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(flexid_python MODULE ${python_sources})
target_link_libraries(flexid_python PRIVATE flexid::model flexid::datasets flexid::ident
  flexid::control flexid::rig)
set(flexid_python_package_dir ${CMAKE_CURRENT_BINARY_DIR}/flexid)
set_target_properties(flexid_python PROPERTIES OUTPUT_NAME _flexid
  LIBRARY_OUTPUT_DIRECTORY ${flexid_python_package_dir})

# The pure-Python files, copied beside the extension at every build.
file(GLOB python_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/flexid/*.py)
add_custom_command(TARGET flexid_python POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E make_directory ${flexid_python_package_dir}
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${python_files} ${flexid_python_package_dir}
  COMMENT "assembling the Python package flexid in ${flexid_python_package_dir}")

# PREFIX/lib/python3.11/site-packages: what PYTHONPATH (or a .pth file) points an interpreter at.
set(FLEXID_PYTHON_INSTALL_DIR
  ${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages
  CACHE STRING "Where cmake --install puts the Python package flexid (relative to the prefix)")
install(TARGETS flexid_python LIBRARY DESTINATION ${FLEXID_PYTHON_INSTALL_DIR}/flexid)
install(FILES ${python_files} DESTINATION ${FLEXID_PYTHON_INSTALL_DIR}/flexid)
