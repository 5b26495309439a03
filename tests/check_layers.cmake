# The library's layers (CMakeLists.txt): the algorithms (CORE) open no file and use neither the IO
# nor the experiment layer; the IO layer (IO) does not use the experiment layer. Run by ctest as
# `cmake -DROOT=... -DCORE=a;b -DIO=c;d -P check_layers.cmake`; fails naming each file and line.
set(core_forbidden
  "#include <fstream>" "#include <cstdio>" "#include <stdio.h>" "#include <filesystem>"
  "#include \"hgg/io.h\"" "#include \"hgg/model_io.h\"" "#include \"hgg/config.h\""
  "#include \"io_text.h\"" "#include \"hgg/experiment.h\"" "#include \"hgg/report.h\""
  "std::ifstream" "std::ofstream" "std::fstream" "fopen(" "std::filesystem")
set(io_forbidden "#include \"hgg/experiment.h\"" "#include \"hgg/report.h\"")

set(failures "")
function(check files forbidden layer)
  foreach(file IN LISTS files)
    if(NOT EXISTS "${ROOT}/${file}")
      list(APPEND failures "${file}: listed in CMakeLists.txt but missing")
      continue()
    endif()
    file(STRINGS "${ROOT}/${file}" lines)
    set(n 0)
    foreach(line IN LISTS lines)
      math(EXPR n "${n} + 1")
      foreach(token IN LISTS forbidden)
        string(FIND "${line}" "${token}" at)
        if(NOT at EQUAL -1)
          list(APPEND failures "${file}:${n}: '${token}' is not allowed in the ${layer} layer")
        endif()
      endforeach()
    endforeach()
  endforeach()
  set(failures "${failures}" PARENT_SCOPE)
endfunction()

check("${CORE}" "${core_forbidden}" "core (algorithm)")
check("${IO}" "${io_forbidden}" "IO")
list(LENGTH CORE core_count)
list(LENGTH IO io_count)
if(failures)
  list(JOIN failures "\n" text)
  message(FATAL_ERROR "layer rules broken:\n${text}")
endif()
message(STATUS "layers: ${core_count} core and ${io_count} IO files follow the rules")
