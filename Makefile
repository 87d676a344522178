# MGS Twin: the two commands a newcomer needs.
#   make run    set up (if needed), run the default scenario, record a bag, print a diagnosis
#   make test   set up (if needed, with test dependencies), lint (ruff), run the whole test suite
#   make test-fast  the same without the tests marked slow (pytest -m "not slow")
#   make lint   ruff check (ruff.toml) alone
.PHONY: run test test-fast lint setup setup-test bench clean
VENV := .venv
ARGS ?=

run: setup
	$(VENV)/bin/mgs run $(ARGS)

test: setup-test lint
	ROS_LOG_DIR=$(CURDIR)/build/ros_log scripts/test.sh $(ARGS)

test-fast: setup-test lint
	ROS_LOG_DIR=$(CURDIR)/build/ros_log MARK="not slow" scripts/test.sh $(ARGS)

lint: setup-test
	$(VENV)/bin/ruff check .

setup:
	@scripts/setup.sh

setup-test:
	@scripts/setup.sh --test

bench: setup
	for b in bench/*.py; do $(VENV)/bin/python $$b; done

clean:
	rm -rf build $(VENV)
