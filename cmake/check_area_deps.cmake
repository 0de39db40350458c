# Fails unless every area's declared DEPS (servoloop_area in CMakeLists.txt) are exactly the
# other areas its headers and sources include: `#include "servoloop/<area>/..."` or a private
# `#include "<area>/..."` in cpp/include/servoloop/<area> and cpp/src/<area>.
#   cmake -DSOURCE_DIR=<repo> -DAREAS="|core:|can:core|dynamics:control,core" -P check_area_deps.cmake
# AREAS is what servoloop_area recorded at configure time (cmake/Areas.cmake).
if(NOT SOURCE_DIR OR NOT AREAS)
  message(FATAL_ERROR "check_area_deps: pass -DSOURCE_DIR=<repo> and -DAREAS=|name:dep,dep|...")
endif()

string(REPLACE "|" ";" declarations "${AREAS}")
set(names "")
foreach(declaration ${declarations})
  string(REPLACE ":" ";" parts "${declaration}")
  list(GET parts 0 name)
  list(LENGTH parts n)
  set(declared_${name} "")
  if(n GREATER 1)
    list(GET parts 1 dep_list)
    string(REPLACE "," ";" declared_${name} "${dep_list}")
  endif()
  list(APPEND names ${name})
endforeach()

set(problems "")
foreach(name ${names})
  file(GLOB_RECURSE files LIST_DIRECTORIES false
       ${SOURCE_DIR}/cpp/include/servoloop/${name}/*.hpp
       ${SOURCE_DIR}/cpp/src/${name}/*.hpp ${SOURCE_DIR}/cpp/src/${name}/*.cpp)
  list(SORT files)
  set(used "")
  foreach(file ${files})
    file(STRINGS ${file} includes REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
    foreach(line ${includes})
      if(line MATCHES "^[ \t]*#[ \t]*include[ \t]*\"(servoloop/)?([A-Za-z0-9_]+)/")
        set(other ${CMAKE_MATCH_2})
        if(other STREQUAL name OR NOT other IN_LIST names OR other IN_LIST used)
          continue()
        endif()
        list(APPEND used ${other})
        if(NOT other IN_LIST declared_${name})
          file(RELATIVE_PATH where ${SOURCE_DIR} ${file})
          string(STRIP "${line}" line)
          list(APPEND problems
               "area '${name}' includes area '${other}' (${where}: ${line}) but does not declare it: add ${other} to servoloop_area(${name} DEPS ...) in CMakeLists.txt, or drop the include")
        endif()
      endif()
    endforeach()
  endforeach()
  foreach(dep ${declared_${name}})
    if(NOT dep IN_LIST used)
      list(APPEND problems
           "area '${name}' declares DEPS ${dep} but includes nothing from it: remove ${dep} from servoloop_area(${name} DEPS ...) in CMakeLists.txt")
    endif()
  endforeach()
  list(SORT used)
  string(REPLACE ";" " " used_text "${used}")
  message(STATUS "${name}: ${used_text}")
endforeach()

if(problems)
  list(LENGTH problems count)
  string(REPLACE ";" "\n  " text "${problems}")
  message(FATAL_ERROR "area dependencies: ${count} problem(s)\n  ${text}")
endif()
