# The two commands of README.md: `make run` and `make test`. Both bootstrap what they need first.
.PHONY: all bootstrap run test bench clean

all: bootstrap

bootstrap:
	@tools/bootstrap.sh

run: bootstrap
	@./ccc run $(ARGS)

test: bootstrap
	@tools/test.sh $(ARGS)

bench: bootstrap
	@. tools/env.sh && for b in benchmarks/bench_*.py; do echo "== $$b"; python $$b || exit 1; done

clean:
	rm -rf build install log
