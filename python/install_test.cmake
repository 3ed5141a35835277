# ctest python_install: `cmake --install --component python` into a scratch prefix, then Debian's
# python imports the package from there (and not from the build tree) and runs a call through it.
file(REMOVE_RECURSE ${PREFIX})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --component python --prefix ${PREFIX}
  RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed: ${rc}")
endif()
set(code "import swept, numpy as np; \
assert swept.__file__.startswith('${PREFIX}/${SUBDIR}/swept/'), swept.__file__; \
n = swept.Network.random(6, 8, 1, 3); \
c, a, _ = swept.CpuEvaluator(n, threads=1).evaluate(np.zeros((2, 3), np.float32), np.zeros((1, 12), np.float32)); \
print('installed', swept.__file__, float(c[0]))")
execute_process(COMMAND ${CMAKE_COMMAND} -E env --unset=PYTHONPATH PYTHONNOUSERSITE=1 PYTHONPATH=${PREFIX}/${SUBDIR}
  ${PYTHON} -c "${code}" WORKING_DIRECTORY ${PREFIX} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "importing the installed package failed: ${rc}")
endif()
