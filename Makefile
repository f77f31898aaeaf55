# Two entry points do all the set-up on a fresh clone: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Torch's AVX2 kernels on every x86-64 machine (lcd/machine.py): with them an AVX-512 CPU trains the generation 1
# of an AVX2 CPU bit for bit (measured on two AMD EPYCs; the episodes after it still differ by machine). Set any
# of them in the environment to choose otherwise.
ifeq ($(shell uname -m),x86_64)
export ATEN_CPU_CAPABILITY ?= avx2
export MKL_ENABLE_INSTRUCTIONS ?= AVX2
export ONEDNN_MAX_CPU_ISA ?= AVX2
endif

.PHONY: demo test test-slow bench lint clean learned-agents learned-agents-v0 gen1-dev gen1-dev-a gen1-dev-b

$(STAMP): pyproject.toml constraints.txt
	@echo "[1/3] install: creating $(VENV) (once per clone)"
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# torch first, pinned to the CPU build on this machine's disk (plain `torch` pulls CUDA).
	@echo "[2/3] install: torch 2.13.0 (CPU build)"
	$(PY) -m pip install --quiet torch==2.13.0
	@echo "[3/3] install: lcd with its extras (dev, rl, ray)"
	$(PY) -m pip install --quiet -e '.[dev,rl,ray]' -c constraints.txt
	touch $(STAMP)

# The main job: the lifelong benchmark (LCD-v2, quick preset, 5 drives) in the living room (LR-1, seed 2, a
# development seed no shipped model trained on): the paper's policy, the benchmark's two ground-truth controls
# (oracle-touch, anti-oracle) and the best learned agent on the development check (its living-room fold never
# saw a living room). One room and seed decide nothing; the evaluation's plan: results/agents-v2/commands.sh.
DEMO_AGENTS ?= paper,oracle-touch,anti-oracle,agents/models/imitation-v2
demo: $(STAMP)
	@echo "demo: the living room's generation 1 (6-9 min on 2 cores the first time, then cached in runs/cache), then 4 five-drive episodes, 2 at a time"
	$(VENV)/bin/lcd compare --protocol v2 --preset quick --datasets LR-1 --seeds 2 --agents $(DEMO_AGENTS) \
		--backend pool --workers 2 --episode-threads 1 --cache runs/cache --out runs/demo
	@echo "The learned agents' evaluation (24 clusters, 288 episodes): results/agents-v2/commands.sh"

# The lifelong benchmark's learned agents (LCD-v2, quick preset, 5 drives an episode), trained on the
# development seeds 0 and 1 of the four workspace kinds (8 rooms; never an evaluation seed: 911-913, 921-926), each
# room's generation 1 trained once at one torch thread (the benchmark's cache key) and kept in runs/cache:
#   imitation-v2   behaviour cloning of oracle-touch, one fold per held-out kind (leave-one-kind-out); its
#                  drives (runs/agents/imitation-v2/drives.npz) also fit the RL agents' starting points;
#   reinforce-v2   REINFORCE on the validation reward, started from imitation fitted on all 8 rooms;
#   dvrl-v2        DVRL's value estimator, started from imitation fitted in its shape on all 8 rooms;
#   ppo-v2         MaskablePPO with the set policy, from scratch.
# RL_STEPS drives each (one retraining per drive). Models land in agents/models/. REINFORCE and DVRL save their
# loop state every 20 drives, MaskablePPO at every rollout (40 drives), and each resumes from it (--resume: an
# interrupted make goes on where it stopped, to the same weights; saving them changes no bit of the model).
RL_STEPS ?= 160
LCD1 := LCD_GEN1_THREADS=1 $(VENV)/bin/lcd --threads 1 train
V2 := --protocol v2 --preset quick --workspace random --train-seeds 0,1 --eval-freq 0 \
	--cache-dir runs/cache --no-progress-bar
R := runs/agents
KINDS := convenience_store living_room conference_room corridor
IMIT := $(R)/imitation-v2/corridor/model.json
# The 8 rooms' generation 1 first, in two halves that `make -j2` trains side by side (a cached room costs
# its reset); every trainer below then finds its rooms in runs/cache, and no two processes train one room.
WARM := LCD_GEN1_THREADS=1 $(VENV)/bin/lcd --threads 1 compare --protocol v2 --preset quick --seeds 0,1 \
	--agents paper --cache runs/cache --warm-only --quiet
gen1-dev: gen1-dev-a gen1-dev-b
gen1-dev-a: | $(STAMP)
	$(WARM) --datasets CS-1,LR-1
gen1-dev-b: | $(STAMP)
	$(WARM) --datasets CR-1,COR-1
# one rule per model: a model whose files exist is kept (remove its runs/agents folder to train it again)
$(IMIT): | $(STAMP) gen1-dev
	$(LCD1) --agent imitation $(V2) --target oracle-touch --leave-one-kind-out --out $(R)/imitation-v2
$(R)/imitation-v2-all/model.json: $(IMIT)
	$(LCD1) --agent imitation $(V2) --target oracle-touch --drives $(R)/imitation-v2 --out $(R)/imitation-v2-all
$(R)/imitation-v2-dvrl-start/model.json: $(IMIT)
	$(LCD1) --agent imitation $(V2) --target oracle-touch --drives $(R)/imitation-v2 --marginal-feature prob_mean \
		--out $(R)/imitation-v2-dvrl-start
$(R)/reinforce-v2/model.json: $(R)/imitation-v2-all/model.json
	$(LCD1) --agent reinforce $(V2) --timesteps $(RL_STEPS) --episodes-per-update 2 --checkpoint-freq 20 --resume \
		--init-from $(R)/imitation-v2-all --out $(R)/reinforce-v2
$(R)/dvrl-v2/model.json: $(R)/imitation-v2-dvrl-start/model.json
	$(LCD1) --agent dvrl $(V2) --timesteps $(RL_STEPS) --checkpoint-freq 20 --resume \
		--init-from $(R)/imitation-v2-dvrl-start --out $(R)/dvrl-v2
$(R)/ppo-v2/model.json: | $(STAMP) gen1-dev
	$(LCD1) --agent maskable-ppo-set $(V2) --timesteps $(RL_STEPS) --n-steps 40 --batch-size 20 --checkpoint-freq 40 --resume \
		--out $(R)/ppo-v2
# the shipped copies in agents/models/, the run folders (sidecar, weights, TensorBoard logs) in $(T), its curves
T := results/agents-v2/training
learned-agents: $(IMIT) $(R)/reinforce-v2/model.json $(R)/dvrl-v2/model.json $(R)/ppo-v2/model.json
	for m in reinforce-v2 dvrl-v2 ppo-v2 $(addprefix imitation-v2/,$(KINDS)); do \
		mkdir -p agents/models/$$m $(T)/$$m && cp $(R)/$$m/model.* agents/models/$$m/ && \
		cp -r $(R)/$$m/model.* $(R)/$$m/tb $(T)/$$m/ || exit 1; done
	$(PY) -m agents.curves $(T)/imitation-v2 $(T)/reinforce-v2 $(T)/dvrl-v2 $(T)/ppo-v2 --out $(T)/curves.png

# The shipped learned agents, one fold per held-out seed (0, 1, 2), each trained on LCD-v0 (quick, 1 drive
# per episode, every workspace kind) over the two other seeds: REINFORCE with leave-one-out replays, and
# imitation of the oracle. About 30 min here with the generation-1 detectors cached.
MODELS := agents/models/reinforce-cv
learned-agents-v0: $(STAMP)
	for k in 0 1 2; do \
		train=$$(echo 0 1 2 | tr ' ' '\n' | grep -v $$k | paste -sd,); \
		$(VENV)/bin/lcd --threads 1 train --agent reinforce --timesteps 32 --preset quick --workspace random \
			--train-seeds $$train --eval-seeds $$k --rounds 1 --samples-per-seed 2 --episodes-per-update 2 \
			--learning-rate 0.01 --eval-freq 0 --checkpoint-freq 0 --cache-dir runs/cache \
			--out runs/agents/reinforce-cv/fold$$k --no-progress-bar || exit 1; \
		mkdir -p $(MODELS)/fold$$k; \
		cp runs/agents/reinforce-cv/fold$$k/model.pt runs/agents/reinforce-cv/fold$$k/model.json $(MODELS)/fold$$k/; \
		$(VENV)/bin/lcd --threads 1 train --agent imitation --preset quick --workspace random \
			--train-seeds $$train --eval-seeds $$k --rounds 1 --cache-dir runs/cache \
			--out runs/agents/imitation-cv/fold$$k --no-progress-bar || exit 1; \
		mkdir -p agents/models/imitation-cv/fold$$k; \
		cp runs/agents/imitation-cv/fold$$k/model.pt runs/agents/imitation-cv/fold$$k/model.json agents/models/imitation-cv/fold$$k/; \
	done

# The habits CI holds the code to, before the tests: ruff's lint and format, and mypy on the packages.
# Two test processes (pytest-xdist), each file's tests in one of them (its module fixtures built once).
TEST_WORKERS ?= 2
test: lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) bench/bench_sim.py

LINTED := lcd lcd_env agents tests bench
TYPED := lcd lcd_env agents

lint: $(STAMP)
	$(VENV)/bin/ruff check $(LINTED)
	$(VENV)/bin/ruff format --check $(LINTED)
	$(PY) -m mypy $(TYPED)

clean:
	rm -rf runs .pytest_cache
