# The two commands of the README. Each sets up what it needs first (idempotent, seconds when done).
#   make demo    the main job
#   make test    the whole test suite
# Everything builds in one optimized profile (--release): the demo and the tests share it, and
# MuJoCo and libtorch loops are many times slower unoptimized.

CARGO ?= cargo

.PHONY: demo test setup build

demo: build
	$(CARGO) run --release --quiet -p wgail-cli --bin wgail -- launch configs/demo.yaml

test:
	scripts/setup --test
	$(CARGO) test --release --workspace --no-fail-fast

build: setup
	$(CARGO) build --release --workspace

setup:
	scripts/setup
