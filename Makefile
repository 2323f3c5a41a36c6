# Watschel: `make demo` runs the main job, `make test` the test suite. Both set up .venv first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PACKAGES := $(sort $(dir $(wildcard watschel_*/setup.py)))
STAMP := $(VENV)/.installed
# A ROS domain of this run's own, traffic on loopback only: parallel runs do not see each other.
ROS_DOMAIN_ID ?= $(shell $(PYTHON) -c 'import random; print(random.randint(1, 100))')
export ROS_DOMAIN_ID
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONUNBUFFERED := 1
PYTEST_ARGS ?=

.PHONY: install system demo test bench clean
install: system $(STAMP)

# Debian packages (AVR toolchain, simavr, clang, Mesa EGL, chromium): installed when missing.
system:
	@.ci/install-system

$(STAMP): requirements.txt $(wildcard watschel_*/setup.py watschel_*/package.xml)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --config-settings editable_mode=compat \
		$(foreach p,$(PACKAGES),-e $(p))
	touch $@

demo: install
	$(PY) -m watschel_bringup.demo

test: install
	$(PY) -m pytest tests $(PYTEST_ARGS)

bench: install
	for b in bench/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log .pytest_cache
