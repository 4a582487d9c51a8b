# Sourced by scripts/test.sh (and by hand for a quick loop, see the README):
# the environment the test command builds in.
#
# On x86_64 with AVX2 (the CI machines and this one) the tests are built for
# AVX2: the particle loop is compiled for AVX2 and for baseline SSE2, chosen
# at run time (lanes::fastest), and on an AVX2 machine the tests only ever
# run the AVX2 copy; with AVX2 on for the whole build the baseline copy is
# never compiled, which shortens the build. Shipped binaries (`release`,
# `pip install ./python`) are built without it and keep both copies.
# (Only the host target gets the flag: the thumbv7em builds do not.)
if [ "$(uname -m)" = x86_64 ] && grep -qw avx2 /proc/cpuinfo; then
    export CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUSTFLAGS="-C target-feature=+avx2"
fi
