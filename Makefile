# sumo-svo: every target creates .venv and installs the project on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
# Extras installed into .venv (CI adds ray, for the Ray backend's tests: .ci/run). The stamp names them, so
# another EXTRAS installs again.
EXTRAS ?= dev
comma  := ,
STAMP  := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))
SCENARIO ?= bottleneck
EPISODES ?= 200
SEED   ?= 0
METHOD ?= truesvo
STEPS  ?= 100000
ARGS   ?=
# make test: pytest-xdist processes, each test file on one of them (--dist loadfile: a file's tests share its
# module-level state, e.g. the Ray cluster of test_experiments.py); TEST_WORKERS=1 runs them in this process.
TEST_WORKERS ?= 2
XDIST   = $(if $(filter 1,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)
RUN     = runs/$(SCENARIO)-$(METHOD)-s$(SEED)
# make eval / make voi: the run trained here if it has a best.pt, else the committed checkpoint of that name.
CHECKPOINT ?= $(firstword $(wildcard $(RUN)/best.pt) checkpoints/$(SCENARIO)-$(METHOD)-s$(SEED)/best.pt)
# Their outputs: beside a checkpoint under runs/, else under out/ (the committed checkpoints/ stay as they are).
EVAL_DIR ?= $(if $(filter runs/%,$(CHECKPOINT)),$(patsubst %/,%,$(dir $(CHECKPOINT))),out/$(notdir $(patsubst %/,%,$(dir $(CHECKPOINT)))))
# Where pip takes torch from: empty = PyPI (on Linux the CUDA build, several GB); the CPU build:
# make install TORCH_INDEX=https://download.pytorch.org/whl/cpu
TORCH_INDEX ?=
TORCH_REQ := $(shell grep -o '"torch[^"]*"' pyproject.toml | tr -d '"')
# Stage 2 (make recog-bottleneck / recog-merge): the decision checkpoint the pipeline starts from (TrueSVO of
# training seed SEED), the variants it trains, and where (a network learns the one policy whose data it saw,
# so each seed's has its own: data/SCENARIO-sSEED, runs/recog-SCENARIO-sSEED-VARIANT).
DECISION ?= checkpoints/$(SCENARIO)-truesvo-s$(SEED)/best.pt
SAMPLES ?= 800000
WORKERS ?= 2
# The budget: the authors' 150,000 on seed 0 (the figures' seed, every variant), 50,000 on the others (the full
# network of Table I's Recog rows; what their committed networks had: docs/RESULTS.md, "Recog of every training seed")
RECOG_UPDATES ?= $(if $(filter 0,$(SEED)),150000,50000)
VARIANTS ?= full wo-map wo-attention
RECOG_DATA ?= data/$(SCENARIO)-s$(SEED)
RECOG_OUT ?= runs/recog-$(SCENARIO)-s$(SEED)
# Networks kept with `sumo-svo keep` (checkpoints/recog-SCENARIO-sSEED-VARIANT): `make recog` trains only the
# variants with no finished network kept there that learned DECISION's data (`sumo-svo kept-networks`), collects
# only if one is left, and evaluates Recog on the kept full network if it serves DECISION. RECOG_KEPT= ignores them.
RECOG_KEPT ?= checkpoints/$(notdir $(RECOG_OUT))
# (asked once, when `make recog` first needs it: the eval sets the variable to its answer)
RECOG_SERVING = $(eval RECOG_SERVING := $(if $(RECOG_KEPT),$(if $(wildcard $(VENV)/bin/sumo-svo),$(shell $(VENV)/bin/sumo-svo kept-networks --prefix $(RECOG_KEPT) --decision $(DECISION) $(VARIANTS)))))$(RECOG_SERVING)
RECOG_TODO = $(strip $(filter-out $(RECOG_SERVING),$(VARIANTS)))
RECOG_FULL = $(if $(filter full,$(RECOG_SERVING)),$(RECOG_KEPT)-full/best.pt,$(RECOG_OUT)-full/best.pt)
# Table I's committed evaluations of DECISION (true, constant:0.5, noise, none): Recog's evaluation reuses each one
# that holds exactly its episodes and checkpoint (checked by SHA-256, never taken unchecked), so only the
# recognition sources run.
RECOG_REUSE ?= docs/results/stage1/$(SCENARIO)-truesvo-s$(SEED)/voi

.PHONY: reproduce calibrate help install test test-fast test-all networks check-networks rollout render bench train-bottleneck train-merge eval voi check-checkpoint seeds sweep-quick recog recog-bottleneck recog-merge clean

help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-18s %s\n", $$1, $$2}'
	@echo "Variables (VAR=value on the command line), now: SCENARIO=$(SCENARIO) METHOD=$(METHOD) SEED=$(SEED) EPISODES=$(EPISODES)"
	@echo "  STEPS=$(STEPS) CHECKPOINT=$(CHECKPOINT) EVAL_DIR=$(EVAL_DIR) TORCH_INDEX=$(TORCH_INDEX)"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(if $(TORCH_INDEX),$(PY) -m pip install --quiet '$(TORCH_REQ)' --index-url $(TORCH_INDEX))
	$(PY) -m pip install --quiet -e '.[$(EXTRAS)]'
	touch $(STAMP)

install: $(STAMP)  ## create .venv and install sumo-svo with its dependencies (torch from PyPI, or from TORCH_INDEX if set)

test: $(STAMP)  ## run the test suite (all but the `expensive` tests) on TEST_WORKERS processes
	$(PY) -m pytest -q $(XDIST)

test-fast: $(STAMP)  ## the tests that need no SUMO or netconvert (seconds): all but `sumo` and `expensive`
	$(PY) -m pytest -q $(XDIST) -m 'not sumo and not expensive'

test-all: $(STAMP)  ## run every test, the expensive learning checks included
	$(PY) -m pytest -q $(XDIST) -m ''

networks: $(STAMP)  ## rebuild every networks/*/*.net.xml from its plain-XML sources with netconvert
	$(VENV)/bin/sumo-svo netgen

check-networks: $(STAMP)  ## report whether the committed networks match their sources
	$(VENV)/bin/sumo-svo netgen --check

rollout: $(STAMP)  ## scripted idm and random policies on SCENARIO (EPISODES, SEED), CSVs under out/
	$(VENV)/bin/sumo-svo rollout --scenario $(SCENARIO) --policy idm --episodes $(EPISODES) --seed $(SEED) --csv out/$(SCENARIO)-idm.csv
	$(VENV)/bin/sumo-svo rollout --scenario $(SCENARIO) --policy random --episodes $(EPISODES) --seed $(SEED) --csv out/$(SCENARIO)-random.csv

render: $(STAMP)  ## draw one idm episode of SCENARIO to out/SCENARIO.gif
	$(VENV)/bin/sumo-svo render --scenario $(SCENARIO) --policy idm --seed $(SEED) --out out/$(SCENARIO).gif

bench: $(STAMP)  ## throughput benchmarks: environment (bare libsumo vs full step) and training (updates/s, inference)
	$(PY) scripts/bench_env.py --json docs/results/bench_env.json
	$(PY) scripts/bench_train.py --json docs/results/bench_train.json

train-bottleneck: $(STAMP)  ## train the decision policy on the bottleneck (METHOD=truesvo|ownsvo|macad STEPS SEED ARGS='--set ...'); resumes an interrupted run
	$(VENV)/bin/sumo-svo train --scenario bottleneck --method $(METHOD) --seed $(SEED) --steps $(STEPS) --out runs/bottleneck-$(METHOD)-s$(SEED) --resume $(ARGS)

train-merge: $(STAMP)  ## the same on the merge scenario
	$(VENV)/bin/sumo-svo train --scenario merge --method $(METHOD) --seed $(SEED) --steps $(STEPS) --out runs/merge-$(METHOD)-s$(SEED) --resume $(ARGS)

eval: $(STAMP) check-checkpoint  ## evaluate CHECKPOINT (runs/SCENARIO-METHOD-sSEED/best.pt if trained here, else the committed checkpoints/SCENARIO-METHOD-sSEED/best.pt) on its scenario: EPISODES episodes at 20 agents -> EVAL_DIR/eval-EPISODES.csv
	$(VENV)/bin/sumo-svo eval --checkpoint $(CHECKPOINT) --episodes $(EPISODES) --agents 20 --seed $(EVAL_SEED) --csv $(EVAL_DIR)/eval-$(EPISODES).csv $(ARGS)

voi: $(STAMP) check-checkpoint  ## value of SVO information of CHECKPOINT (as for eval): true vs constant:0.5, noise, none on the same EPISODES seeds -> EVAL_DIR/voi/
	$(VENV)/bin/sumo-svo voi --checkpoint $(CHECKPOINT) --episodes $(EPISODES) --agents 20 --seed $(EVAL_SEED) --out $(EVAL_DIR)/voi $(ARGS)

check-checkpoint:
	@test -f "$(CHECKPOINT)" || { echo "make: no checkpoint $(CHECKPOINT): train it (make train-$(SCENARIO) METHOD=$(METHOD) SEED=$(SEED)) or pass CHECKPOINT=path/best.pt (committed ones: ls checkpoints/)" >&2; exit 2; }

# Over training seeds (issue: every claim over more than one training seed): `sumo-svo sweep` of one scenario.
SEEDS ?= 0 1 2
EVAL_SEED ?= 100000
SVO ?= random
JOBS ?= 2
SEED_METHODS ?= truesvo macad
SEED_REFERENCE ?= $(lastword $(SEED_METHODS))

seeds: $(STAMP)  ## SEED_METHODS (truesvo macad) on SCENARIO for each of SEEDS (SVO=random|choice:0,1; JOBS processes at a time): train or resume (a committed checkpoints/<run> of the same recipe is used as is), evaluate best.pt on EPISODES paired episodes (TrueSVO: true and noise), then the over-seeds tables runs/seeds-SCENARIO[-tag].md
	$(VENV)/bin/sumo-svo sweep --scenarios $(SCENARIO) --seeds $(SEEDS) --methods $(SEED_METHODS) --reference $(SEED_REFERENCE) \
	  --steps $(STEPS) --svo $(SVO) --episodes $(EPISODES) --eval-seed $(EVAL_SEED) --jobs $(JOBS) $(ARGS)

CALIB_LAYOUTS ?= packed paper
calibrate: $(STAMP)  ## issue 19's calibration: MACAD at 40k decisions per spawn layout (grids/calibration.toml, runs/calibration/, resumable) and idm, 200 episodes from seed 50000 per layout -> docs/results/calibration/
	$(VENV)/bin/sumo-svo sweep --grid grids/calibration.toml --runs runs/calibration --jobs $(JOBS) $(ARGS)
	for sc in bottleneck merge; do for layout in sparse $(CALIB_LAYOUTS); do \
	  $(VENV)/bin/sumo-svo rollout --scenario $$sc --policy idm --episodes 200 --seed 50000 --set spawn=$$layout --quiet \
	    --csv docs/results/calibration/idm-$$sc-$$layout.csv || exit 1; done; done

QUICK ?=
TRAIN ?=
reproduce: $(STAMP)  ## the paper's suite (grids/reproduce.toml): Table I, Fig. 3, Figs. 4-5 from the committed checkpoints into out/reproduce/ (JOBS at a time; QUICK=1: a smoke run of a few minutes into out/reproduce-quick/; TRAIN=1: train every run first, stage 2 too; REUSE=docs/results: start from the committed evaluation CSVs, each checked before it is reused)
	$(VENV)/bin/sumo-svo reproduce --jobs $(JOBS) $(if $(QUICK),--quick) $(if $(TRAIN),--train) $(if $(REUSE),--reuse-results $(REUSE)) $(ARGS)

sweep-quick: $(STAMP)  ## `sumo-svo sweep --quick`: truesvo and macad on the bottleneck at tiny budgets, trained and evaluated in a few minutes (runs/*-quick-s0)
	$(VENV)/bin/sumo-svo sweep --quick $(ARGS)

recog: $(STAMP)  ## stage 2 on SCENARIO from DECISION (TrueSVO seed SEED): collect SAMPLES, train VARIANTS (the 3 recognition variants) not yet kept in checkpoints/, evaluate Recog (the full network) vs the controls
	@for v in $(filter-out $(RECOG_TODO),$(VARIANTS)); do \
	  echo "make recog: $$v is kept in $(RECOG_KEPT)-$$v, trained on $(DECISION)'s data; not trained again (RECOG_KEPT= retrains it)"; done
	$(if $(RECOG_TODO),$(VENV)/bin/sumo-svo collect --checkpoint $(DECISION) --scenario $(SCENARIO) --samples $(SAMPLES) --workers $(WORKERS) --out $(RECOG_DATA))
	$(if $(RECOG_TODO),for v in $(RECOG_TODO); do \
	  $(VENV)/bin/sumo-svo train-recog --data $(RECOG_DATA) --variant $$v --updates $(RECOG_UPDATES) --out $(RECOG_OUT)-$$v --resume || exit 1; done)
	$(if $(filter full,$(VARIANTS)),$(VENV)/bin/sumo-svo voi --checkpoint $(DECISION) --scenario $(SCENARIO) --episodes $(EPISODES) --agents 20 --seed $(EVAL_SEED) \
	  --sources true recog:$(RECOG_FULL) recog-mean:$(RECOG_FULL) constant:0.5 noise none --reuse --out $(RECOG_OUT)-voi \
	  $(if $(wildcard $(RECOG_REUSE)),--reuse-from $(RECOG_REUSE)),\
	  @echo "make recog: no full network in VARIANTS=$(VARIANTS), so no Recog evaluation")

recog-bottleneck:  ## `make recog` on the bottleneck (SEED=1 VARIANTS=full: seed 1's network for Table I; DECISION=... another checkpoint)
	$(MAKE) recog SCENARIO=bottleneck

recog-merge:  ## `make recog` on the merge
	$(MAKE) recog SCENARIO=merge

clean:  ## remove the virtualenv and outputs
	rm -rf $(VENV) out build *.egg-info
