add_executable(gigapose gigapose.cc)
target_link_libraries(gigapose PRIVATE gigapose_exe)
# build/gigapose, as the README and scripts call it.
set_target_properties(gigapose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
