# -DSPLINERL_SANITIZE=ON builds everything with ASan and UBSan.
if(SPLINERL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  message(STATUS "splinerl: AddressSanitizer + UndefinedBehaviorSanitizer enabled")
endif()
