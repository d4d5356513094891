# The two commands of the README. Both install what is missing first.
.PHONY: setup run test bench lint

EXPERIMENT ?= experiments/table5.toml

setup:
	@scripts/setup.sh

run: setup
	cargo build --release --workspace --bins
	target/release/orchestrator run $(EXPERIMENT)

test: setup
	cargo build --workspace --bins
	cargo test --workspace

bench: setup
	cargo bench -p uav-solvers --bench solvers

lint: setup
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
