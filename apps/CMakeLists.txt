add_executable(gigapose gigapose.cc)
target_link_libraries(gigapose PRIVATE gigapose_exe)
