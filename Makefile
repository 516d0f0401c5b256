# cdpr_workspace: set-up, tests, main job.  Everything lives in .venv/ at the top.
VENV    := $(CURDIR)/.venv
PY      := $(VENV)/bin/python
BUILD   := $(CURDIR)/build/msg_defs
STAMP   := $(VENV)/.cdpr_setup_stamp
AOT     := $(CURDIR)/cdpr_workspace/compiled/_aot_index.py
ROS_ENV := ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

.PHONY: setup test run bench fuzz load speed docs performance clean

CLOSURES := $(CURDIR)/cdpr_workspace/certify/_closure_cache.json
WARM     := $(VENV)/.cdpr_numba_warm
KERNELS  := $(wildcard cdpr_workspace/*/*kernel*.py) cdpr_workspace/model/cable.py cdpr_workspace/model/conditions.py \
            cdpr_workspace/model/interference.py \
            cdpr_workspace/compiled/jit.py cdpr_workspace/warmup.py

setup: $(STAMP) $(AOT) $(CLOSURES) $(WARM)

# Re-run only when the pins, the package metadata or the interfaces change.
$(STAMP): requirements.txt setup.py package.xml $(wildcard msg_defs/*/*) msg_defs/CMakeLists.txt msg_defs/package.xml \
          scripts/venv_local_setup.sh
	mkdir -p $(CURDIR)/build
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	AMENT_PREFIX_PATH=$(VENV) PATH=$(VENV)/bin:$$PATH \
	  cmake -S msg_defs -B $(BUILD) -DCMAKE_PREFIX_PATH=$(VENV) \
	    -DCMAKE_INSTALL_PREFIX=$(VENV) -DPython3_EXECUTABLE=$(PY) \
	    -DBUILD_TESTING=OFF > $(CURDIR)/build/msg_defs.cmake.log
	AMENT_PREFIX_PATH=$(VENV) PATH=$(VENV)/bin:$$PATH \
	  $(MAKE) -s -C $(BUILD) -j2 install > $(CURDIR)/build/msg_defs.make.log
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	# setup.cfg puts the executables in lib/cdpr_workspace/ (where ros2 run looks);
	# the venv's bin/ gets links to them.
	for exe in cdpr-workspace workspace_node; do ln -sf ../lib/cdpr_workspace/$$exe $(VENV)/bin/$$exe; done
	$(PY) -c "import cdpr_workspace, cdpr_workspace_msgs.msg"
	for shell in sh bash; do sed 's|@VENV@|$(VENV)|' scripts/venv_local_setup.sh > $(VENV)/local_setup.$$shell; done
	touch $(STAMP)

# The kernels of the IK, the propagation and the polygons compiled ahead of time
# (the command line's `ik` and one-thread `section` start without numba);
# rebuilt when their sources change (cdpr_workspace ignores a stale one).
$(AOT): $(STAMP) cdpr_workspace/model/cable.py cdpr_workspace/model/conditions.py cdpr_workspace/model/interference.py \
        cdpr_workspace/kinematics/ik_kernel.py cdpr_workspace/kinematics/crane_kernel.py \
        cdpr_workspace/kinematics/continuation_kernel.py cdpr_workspace/section/propagation_kernel.py \
        cdpr_workspace/compiled/jit.py scripts/build_aot.py
	$(PY) scripts/build_aot.py

# The certification formulas derived by sympy once (30-60 s), not at a request.
$(CLOSURES): $(STAMP) cdpr_workspace/certify/formulas.py
	$(PY) -W ignore::RuntimeWarning -c "from cdpr_workspace.certify.formulas import CLOSURE_VARIANTS, closure_sources, \
	  geometry_sources; [closure_sources(*v) for v in CLOSURE_VARIANTS]; geometry_sources()"
	test -s $(CLOSURES) && touch $(CLOSURES)

# numba's on-disk cache filled with every signature a serving node uses (its
# warm-up then loads them in about 2 s instead of compiling for 100 s).
# The old cache goes first: its index checks each kernel's own source file,
# not those of the kernels it calls from other modules (conditions.py calls
# interference.py, the IK calls cable.py), so an edited callee would be stale.
$(WARM): $(STAMP) $(KERNELS)
	find $(CURDIR)/cdpr_workspace -name '*.nbi' -delete -o -name '*.nbc' -delete
	$(PY) -m cdpr_workspace.warmup
	touch $(WARM)

test: setup
	$(ROS_ENV) $(PY) -m pytest -q -n 2 --dist loadfile test

run: setup
	$(ROS_ENV) ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42} $(VENV)/bin/cdpr-workspace serve \
	  --params config/cdpr_workspace.yaml --record bags

# Quick benchmarks (a minute); fuzz and load take longer (about 20 and 2 minutes).
bench: setup
	$(PY) bench/bench_ik.py
	$(PY) bench/bench_section.py
	$(PY) bench/bench_polygons.py
	$(ROS_ENV) $(PY) bench/bench_actions.py

fuzz: setup
	$(ROS_ENV) $(PY) bench/fuzz_services.py 10000

load: setup
	$(ROS_ENV) $(PY) bench/bench_concurrency.py 20
	$(ROS_ENV) $(PY) bench/bench_latency.py 1000
	$(ROS_ENV) $(PY) bench/bench_lost_calls.py 45
	$(ROS_ENV) $(PY) bench/bench_starvation.py

speed: setup
	$(PY) bench/bench_speed.py 64be970 5 3
	$(PY) scripts/compare_labels.py 64be970

# Regenerate docs/paper_cases.md and the bad-input table of docs/reliability.md.
docs: setup
	$(PY) scripts/paper_cases.py
	$(PY) scripts/parameter_table.py
	$(ROS_ENV) $(PY) scripts/reliability_report.py

# Regenerate docs/performance.md from the benchmarks (about 15 min on 2 cores;
# ARGS="bench_ik bench_path" runs only those and keeps the other tables).
performance: setup
	$(ROS_ENV) $(PY) scripts/performance_report.py $(ARGS)

clean:
	rm -rf build $(VENV) *.egg-info cdpr_workspace/compiled/_aot.*.so $(AOT) $(CLOSURES)
