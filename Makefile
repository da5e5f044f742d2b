# The two set-up commands of the README: `make train` (the main job) and `make test` (the whole suite).
# Both create the virtual environment when it is missing. Every version, torch's included, is pinned in one
# place, requirements.lock: the torch line is installed first (the local CPU wheel), so that pip never
# resolves a multi-GB CUDA build, then the package with the whole lock as constraints.
# TORCH_INDEX: the one place to ask for another build of that torch, from a wheel index. On a CUDA machine,
# from a fresh venv (an installed CPU torch already satisfies the pin):
#   rm -rf .venv && make venv TORCH_INDEX=https://download.pytorch.org/whl/cu130
# then device=cuda (or cuda:N) in any app; without a CUDA build or a GPU it fails in one line, at once.
LOCK := requirements.lock
TORCH_PIN := $(shell grep '^torch==' $(LOCK))
TORCH_INDEX ?=
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: venv lock browser-deps train test numerics demos benchmark experiment report

$(VENV)/.installed: pyproject.toml Makefile $(LOCK)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX)) '$(TORCH_PIN)'
	$(PY) -m pip install --quiet -c $(LOCK) -e '.[dev]'
	touch $@

venv: $(VENV)/.installed

# Re-make requirements.lock from a fresh venv (after a change of pyproject.toml's dependencies).
lock:
	rm -rf $(VENV).lock && $(PYTHON) -m venv $(VENV).lock
	$(VENV).lock/bin/python -m pip install --quiet '$(TORCH_PIN)'
	$(VENV).lock/bin/python -m pip install --quiet -e '.[dev]'
	{ sed -n '/^#/p' $(LOCK); $(VENV).lock/bin/python -m pip freeze --exclude-editable \
		| sed 's/^\(torch==[^+]*\)+.*/\1/'; } > $(LOCK).new && mv $(LOCK).new $(LOCK) && rm -rf $(VENV).lock

# Main job: MAGAISIL from sub-optimal demonstrations on Task I with the simulated trainer, then on each of
# Tasks I-III the paper's test (greedy, the fixed start) and 20 seeded perturbed starts, greedy and sampled:
# one line per task with both (conf/evaluate.yaml). MLflow store: outputs/mlflow.db (the `mlflow ui` line).
# A second `make train` refuses, in one line, to reuse outputs/runs/main, which holds the first run:
#   make train TRAIN_ARGS=resume=outputs/runs/main    continues it (after a crash)
#   make train TRAIN_ARGS=overwrite=true              replaces it
# The evaluations belong to the run just trained (or resumed): one older than the checkpoint is replaced;
# one newer (a finished run resumed: nothing changed) is current, and evaluate prints it without a rerun.
TRAIN_ARGS ?=
MAIN := outputs/runs/main
train: venv
	$(PY) -m magaisil.train task=task1 algo=magaisil demos=suboptimal trainer=simulated seed=0 \
		run_dir=$(MAIN) $(TRAIN_ARGS)
	for t in task1 task2 task3; do \
		stale=true; [ $(MAIN)/eval/$$t/metrics.json -nt $(MAIN)/checkpoint.pt ] && stale=false; \
		$(PY) -m magaisil.evaluate checkpoint=$(MAIN) task=$$t overwrite=$$stale || exit 1; done
	@echo "MLflow: $(VENV)/bin/mlflow ui --backend-store-uri sqlite:///outputs/mlflow.db  (then http://127.0.0.1:5000)"

# The review page's end-to-end tests drive Debian's chromium through chromium-driver. Best effort: when
# they cannot be installed, those tests are reported as skipped with the reason.
browser-deps:
	@if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then \
		SUDO=""; [ "$$(id -u)" -eq 0 ] || SUDO="sudo"; \
		{ command -v apt-get >/dev/null 2>&1 \
			&& timeout 900 $$SUDO apt-get update -qq \
			&& DEBIAN_FRONTEND=noninteractive timeout 900 $$SUDO apt-get install -y -qq chromium chromium-driver; } \
		|| echo "warning: chromium/chromium-driver not installed; the browser tests will be skipped" >&2; \
	fi

# Lint first (ruff check, ruff format --check), then the whole suite, then the numerics-sensitive tests
# (`-m numerics`: golden pins, the fast path, re-recordings, batch == solo) once more under each
# ATEN_CPU_CAPABILITY of NUMERICS_CAPABILITIES, each in a fresh process, so that a developer on one processor
# sees what a user on another sees. ATen accepts a capability the CPU lacks and dies of SIGILL on its first
# kernel (ATEN_CPU_CAPABILITY=avx512 on an AVX2-only EPYC, torch 2.13), so one above the CPU's own is skipped
# with a note, and the CPU's own (native AVX2 here: the suite itself ran under it) is not run twice. The
# reruns collect only the files that carry the marker and run side by side, TEST_WORKERS shared between them;
# each one's output is printed when all are done. Exit 5 (no test carries the marker) is not a failure.
# TEST_WORKERS: pytest-xdist processes, one file each at a time (--dist loadfile keeps a module's fixtures
# in one process). 2 fills this project's 2-core machine (the suite is one core's work otherwise: 24 min of
# pytest there at 154f3d6); each worker holds up to ~1.1 GB, so raise it by cores and memory.
NUMERICS_CAPABILITIES ?= avx2 default
NUMERICS_FILES = $(shell grep -l "mark.numerics" tests/test_*.py)
TEST_WORKERS ?= 2
test: venv browser-deps
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile
	@$(MAKE) --no-print-directory numerics

# The numerics reruns alone (`make numerics`), as `make test` ends.
numerics: venv
	@capability='import torch; print(torch.backends.cpu.get_cpu_capability())'; \
	native=$$(env -u ATEN_CPU_CAPABILITY $(PY) -c "$$capability") || exit 1; \
	suite=$$($(PY) -c "$$capability") || exit 1; \
	caps=""; \
	for cap in $(NUMERICS_CAPABILITIES); do \
		if [ "$$(echo $$cap | tr a-z A-Z)" = "$$suite" ]; then \
			echo "make test: ATEN_CPU_CAPABILITY=$$cap is the suite's own: it ran under it"; continue; \
		fi; \
		case "$$cap:$$native" in \
			default:*|avx2:AVX2|avx2:AVX512*|avx512:AVX512*) caps="$$caps $$cap" ;; \
			*) echo "make test: skipping ATEN_CPU_CAPABILITY=$$cap, which this CPU ($$native) lacks" ;; \
		esac; \
	done; \
	[ -n "$$caps" ] || exit 0; \
	n=$$(echo $$caps | wc -w); workers=$$(( $(TEST_WORKERS) / n )); \
	[ $$workers -ge 2 ] && xdist="-n $$workers --dist loadfile" || xdist="-n 0"; \
	logs=$$(mktemp -d); \
	echo "make test: the numerics tests again under ATEN_CPU_CAPABILITY=$$(echo $$caps | sed 's/ /, /g')"; \
	for cap in $$caps; do \
		( ATEN_CPU_CAPABILITY=$$cap $(PY) -m pytest -q -m numerics $$xdist $(NUMERICS_FILES) \
			> $$logs/$$cap.log 2>&1; echo $$? > $$logs/$$cap.rc ) & \
	done; \
	wait; \
	status=0; \
	for cap in $$caps; do \
		echo "make test: ATEN_CPU_CAPABILITY=$$cap"; cat $$logs/$$cap.log; rc=$$(cat $$logs/$$cap.rc); \
		[ $$rc -eq 0 ] || [ $$rc -eq 5 ] || status=$$rc; \
	done; \
	rm -rf $$logs; exit $$status

# Re-records the six shipped datasets: refused while they exist, unless `make demos OVERWRITE=true`.
OVERWRITE ?= false
demos: venv
	$(PY) -m magaisil.demos --multirun task=task1,task2,task3 expert=optimal,suboptimal overwrite=$(OVERWRITE) \
		'out=datasets/$${task.name}_$${expert.name}.pt'

benchmark: venv
	$(PY) benchmarks/env_throughput.py
	$(PY) benchmarks/train_speed.py

# The paper's experiment and its ablations (conf/experiment/$(EXPERIMENT).yaml): 12 rows x 10 seeds on Task I,
# two jobs at a time, then the report in outputs/reports/$(EXPERIMENT)/report.md.
EXPERIMENT ?= paper
experiment: venv
	$(PY) -m magaisil.train +experiment=$(EXPERIMENT)
	$(PY) -m magaisil.report outputs/sweeps/$(EXPERIMENT)

# The report of a sweep: `make report SWEEP=outputs/sweeps/paper`; without SWEEP, the latest sweep under
# outputs/sweeps/ (each sweep prints its own report command when it ends).
SWEEP ?=
report: venv
	$(PY) -m magaisil.report $(SWEEP)
