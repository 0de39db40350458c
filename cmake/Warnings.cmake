# Compiler warnings (as errors with SERVOLOOP_WERROR=ON, as CI builds) and sanitizers.
function(servoloop_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                         -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual)
  if(SERVOLOOP_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

if(SERVOLOOP_SANITIZE)
  add_compile_options(-fsanitize=${SERVOLOOP_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${SERVOLOOP_SANITIZE})
endif()
