# The Python module flexid (docs/python.md): the pybind11 extension _flexid (src/) and the pure
# Python package flexid/ around it, assembled in ${CMAKE_CURRENT_BINARY_DIR}/flexid so that
# PYTHONPATH=build/python imports it from the build tree, and installed by `cmake --install` into
# PREFIX/lib/pythonX.Y/site-packages/flexid. Python3 and pybind11 are found by the top-level
# CMakeLists.txt.

file(GLOB python_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(flexid_python MODULE ${python_sources})
target_link_libraries(flexid_python PRIVATE flexid::model flexid::datasets flexid::ident
  flexid::control flexid::rig flexid::studies)
set(flexid_python_package_dir ${CMAKE_CURRENT_BINARY_DIR}/flexid)
set_target_properties(flexid_python PROPERTIES OUTPUT_NAME _flexid
  LIBRARY_OUTPUT_DIRECTORY ${flexid_python_package_dir})

# The pure-Python files, copied beside the extension whenever one changes (building
# flexid_python copies them too).
file(GLOB python_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/flexid/*.py)
set(copied_python_files)
foreach(python_file ${python_files})
  get_filename_component(python_file_name ${python_file} NAME)
  add_custom_command(OUTPUT ${flexid_python_package_dir}/${python_file_name}
    COMMAND ${CMAKE_COMMAND} -E copy ${python_file} ${flexid_python_package_dir}/${python_file_name}
    DEPENDS ${python_file})
  list(APPEND copied_python_files ${flexid_python_package_dir}/${python_file_name})
endforeach()
add_custom_target(flexid_python_package ALL DEPENDS ${copied_python_files})
add_dependencies(flexid_python flexid_python_package)

# PREFIX/lib/python3.11/site-packages: what PYTHONPATH (or a .pth file) points an interpreter at.
set(FLEXID_PYTHON_INSTALL_DIR
  ${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages
  CACHE STRING "Where cmake --install puts the Python package flexid (relative to the prefix)")
install(TARGETS flexid_python LIBRARY DESTINATION ${FLEXID_PYTHON_INSTALL_DIR}/flexid)
install(FILES ${python_files} DESTINATION ${FLEXID_PYTHON_INSTALL_DIR}/flexid)
