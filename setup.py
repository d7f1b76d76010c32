"""The one compiled part of the package: the online identifier's kernels (a C library that
``kinexplore.identification.online.kernels`` loads).  Everything else is in pyproject.toml."""

from setuptools import Extension, setup

setup(ext_modules=[Extension("kinexplore.identification.online._kernels",
                             ["identification/online/_kernels.c"],
                             extra_compile_args=["-O2", "-fno-fast-math"])])
