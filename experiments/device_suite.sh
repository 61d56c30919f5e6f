#!/usr/bin/env bash
# One device visit: versions, then the stages named in $STAGES (default "env experts render"):
#   env, experts, render  benchmarks (jax + warp), expert success rates, render benchmarks;
#   agents                train_agent.py for each task in $TASKS at once (state inputs,
#                         $AGENT_S seconds each, resumable workdirs under $RUNS; a new one starts
#                         from $WARM_START_DIR/agent_<task>.npz if there), then evaluate.py;
#   dataset               a $DS_EPISODES-episode dataset under $RUNS/dataset (resumed if there);
#   reps                  train_representation.py for each model in $REP_MODELS at once for
#                         $REP_S seconds (held-out bar metrics every $REP_EVAL_EVERY_S s into
#                         evals.csv), then (at once) evaluate_representation.py and
#                         embedding_range.py;
#   untrained_ranges      embedding ranges of colour segmentation and random projection
#   share_probe           $PROBE_JOBS processes at once step the lift env at a study job's GPU share
#                         each (tools/device/share_probe.py): do a study's jobs fit?
#   study                 a slice of the paper's studies through run_sweep.py (see the stage;
#                         STUDY_POPULATION=1 trains each run's seeds as one program)
#   popbench              benchmark_agent.py: training throughput of populations $POP_SIZES
#   learnerbench          benchmark_learner.py: the learner update alone ($LB_TASKS heads)
#   unpack                restores checkpoints (and compile caches) of an earlier visit's pack
#                         (carried as runs/carry/, or CKPT_PARTS_DIR="d1 d2 ...": a cache's parts
#                         carried one directory per call are joined across them)
#   pack                  $RUNS' CSVs, JSONs, logs, newest figures and the agent workdirs' warm
#                         starts ($RUNS/warm_starts/agent_<task>.npz, for WARM_START_DIR) into $OUT/runs.tar.gz,
#                         each workdir's newest checkpoint into $OUT/ckpts.tar.gz.part* (15 MB parts;
#                         8 files return), and the compile caches into $OUT/cache.tar.gz
#                         (in 15 MB parts when bigger; PACK_CACHE_DIRS=cache/jax for XLA's
#                         alone; left behind, and said, where the return has no room for them).
# Compiled programs persist in $RUNS/cache: JAX's compilation cache (programs that took over
# $CACHE_MIN_COMPILE_S s to compile) and MuJoCo Warp's kernel cache, so that a later visit that
# carries them back skips the compiles (minutes on a fresh machine: session 5, H100, the lift
# program's first two chunks after a resume took 181 s instead of about 22 s).
# Concurrent jobs share the GPU: each gets XLA_PYTHON_CLIENT_MEM_FRACTION=$MEM_FRACTION; MPS=1
# starts CUDA MPS for the visit (quit on exit); GPU_MONITOR_S=N samples the GPU's memory and
# utilisation every N s into $OUT/gpu_memory.txt.
# An item "agents+reps" of $STAGES runs those stages at once (start MPS with MPS=1).
# Run on the GPU machine after `source .device/prelude.sh` (see BUILD_NOTES.md). Writes $OUT/*.
set -uo pipefail
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
export PYTHONUNBUFFERED=1
{ date -u; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader;
  python3 -m pip list 2>/dev/null | grep -i -E "^(jax|jaxlib|jax-cuda|mujoco|warp|flax|optax|orbax|numpy) "; } > "$OUT/versions.txt"
cat "$OUT/versions.txt"
STAGES=${STAGES:-"env experts render"}
RUNS=${RUNS:-runs/device}
mkdir -p "$RUNS"
RUNS_ABS=$(cd "$RUNS" && pwd)
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$RUNS_ABS/cache/jax}
export JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=${CACHE_MIN_COMPILE_S:-5}
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-$RUNS_ABS/cache/warp}
# MuJoCo Warp's kernels built ahead of time on the CPU machine (tools/device/warp_kernels.sh; the
# prelude keeps them under $DEVICE_KERNELS): into this visit's Warp cache, never over a file
# there. A fresh machine then loads the physics step's modules instead of building them (138 s
# of session 40's lift command).
kernels=${DEVICE_KERNELS:-/tmp/warp-kernels}
if [ -f "$kernels/.unpacked" ]; then
  mkdir -p "$WARP_CACHE_PATH"
  (cd "$kernels" && tar cf - --exclude=.unpacked .) | tar xf - -C "$WARP_CACHE_PATH" --skip-old-files \
    && echo "warp kernels built ahead of time: $(find "$kernels" -mindepth 2 -maxdepth 2 -type d | wc -l) modules in $WARP_CACHE_PATH"
elif [ -z "$(ls -A "$WARP_CACHE_PATH" 2>/dev/null)" ]; then
  echo "no warp kernels built ahead of time and none cached: each job compiles Warp's modules" \
       "(145-155 s a job, session 52; tools/device/warp_kernels.sh builds them on the CPU machine)"
fi
# GPU_MONITOR_S=N: the GPU's memory in use, its utilisation (the share of the last sample
# period in which a kernel ran: whether more jobs at once could gain) and each process's memory
# (nvidia-smi) into $OUT/gpu_memory.txt now and every N s of the visit, to see what ran out when
# jobs fail (session 48: seven study jobs ran out of an H100's memory in their first 30 s).
gpu_memory_used() { nvidia-smi --query-gpu=memory.used --format=csv,noheader 2>&1 | head -1; }
gpu_use() {   # "N MiB, U %"
  nvidia-smi --query-gpu=memory.used,utilization.gpu --format=csv,noheader 2>&1 | head -1; }
gpu_memory_by_process() {   # "pid, N MiB" lines; nothing when no process holds GPU memory
  nvidia-smi --query-compute-apps=pid,used_memory --format=csv,noheader; }
gpu_memory_sample() {
  echo "$(date -u +%T) $(gpu_use) | $(gpu_memory_by_process 2>&1 | tr '\n' ';')"
}
monitor_pid=""
if [ -n "${GPU_MONITOR_S:-}" ]; then
  gpu_memory_sample >> "$OUT/gpu_memory.txt"
  ( while sleep "$GPU_MONITOR_S"; do gpu_memory_sample; done ) >> "$OUT/gpu_memory.txt" 2>&1 &
  monitor_pid=$!
fi
mps_started=0
if [ "${MPS:-0}" = 1 ]; then   # CUDA MPS: concurrent processes share the GPU's SMs
  export CUDA_MPS_PIPE_DIRECTORY=/tmp/mps_pipe CUDA_MPS_LOG_DIRECTORY=/tmp/mps_log
  mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
  nvidia-cuda-mps-control -d && echo "MPS on" && mps_started=1
fi
on_exit() {
  [ -z "$monitor_pid" ] || kill "$monitor_pid" 2> /dev/null
  [ "$mps_started" = 0 ] || echo quit | nvidia-cuda-mps-control
}
trap on_exit EXIT
# A $REP_MODELS item "model[:flag=value[,flag=value]]" -> its workdir name under $RUNS and flags.
rep_workdir() { local opts=""; [[ $1 == *:* ]] && opts=_$(echo "${1#*:}" | tr -d '=.' | tr ',' '_')
                echo "rep_${1%%:*}$opts"; }
rep_flags() { [[ $1 == *:* ]] && echo "${1#*:}" | tr ',' '\n' | sed 's/^/--/' | tr '\n' ' '; true; }
# Lines that drown a stage's table: module load times, MuJoCo Warp's solver-iteration warnings.
WARP_NOISE="^Module|took .* ms|iterations limit reached|To disable the print warning"
# The embedding range of model $1 at size $2 on $RUNS/dataset, into directory $3; its log is
# $3/range_$2.log, or appended to $4 when given. Several run at once: each gets a share of the GPU
# (two at XLA's default 75% ran out of memory, session 10). RANGE_MEM_FRACTION, RANGE_TIMEOUT and
# RANGE_BATCHES set its share, time limit and batches.
range_job() {
  mkdir -p "$3"
  local log=${4:-$3/range_$2.log}
  [ -n "${4:-}" ] || : > "$log"
  XLA_PYTHON_CLIENT_MEM_FRACTION=${RANGE_MEM_FRACTION:-0.2} timeout ${RANGE_TIMEOUT:-150} \
    python3 experiments/embedding_range.py --model="$1" --size="$2" --representation_dir="$3" \
    --dataset_dir="$RUNS/dataset" --num_batches=${RANGE_BATCHES:-40} >> "$log" 2>&1
}
# Waits up to $1 s until no process holds GPU memory (nvidia-smi), and says what is left.
wait_gpu_idle() {
  command -v nvidia-smi > /dev/null || return 0
  local i apps
  for ((i = 0; i < $1; i++)); do
    apps=$(gpu_memory_by_process 2>/dev/null)
    [ -z "$apps" ] && break
    sleep 1
  done
  echo "GPU memory in use after ${i} s: $(gpu_memory_used)${apps:+ (still held: $(echo "$apps" | tr '\n' ';'))}"
}
wait_all() { local rc=0; for p in "$@"; do wait "$p" || rc=$?; done; return $rc; }
# The study stage's sweep under `timeout $1`, its jobs stopping themselves $2 s after the sweep
# began (one that takes a freed slot later gets what is left; none starts with less than
# STUDY_MIN_JOB_S s left, default 150: the first chunk's compile), logged to $3.
# Each job gets MEM_FRACTION of the GPU when it is set (so that "agents+study" fits), else
# run_sweep's share for STUDY_PARALLEL jobs (run_sweep.memory_share).
study_sweep() {
  ${MEM_FRACTION:+env XLA_PYTHON_CLIENT_MEM_FRACTION=$MEM_FRACTION} \
  timeout "$1" python3 experiments/run_sweep.py --sweep=${STUDY:-scheduling:lift} \
    --seeds=${STUDY_SEEDS:-1} ${STUDY_FIRST_SEED:+--first_seed=$STUDY_FIRST_SEED} \
    --root="$RUNS/sweeps" --representation_root="$RUNS/representations" \
    --budget_env_steps=${STUDY_STEPS:-3000000} --parallel=${STUDY_PARALLEL:-4} \
    ${STUDY_ENVS:+--budget_num_envs=$STUDY_ENVS} \
    --stop_after_s="$2" --min_job_s=${STUDY_MIN_JOB_S:-150} --extra_flag=--save_replay=false \
    --extra_flag=--progress=false ${STUDY_POPULATION:+--population} \
    ${STUDY_CARRIED:+--carried_root="$STUDY_CARRIED"} \
    $(for f in ${STUDY_FLAGS:-}; do printf -- "--extra_flag=%s " "$f"; done) > "$3" 2>&1
}
# The device tool returns files of at most 16 MiB: $OUT/$1, if bigger than $PACK_PART_BYTES
# (15 MB), travels as $1.part* (`cat $1.part* > $1`); an earlier pack's parts never stay stale.
return_in_parts() {
  local name=$1
  if [ "$(stat -c %s "$OUT/$name")" -gt "${PACK_PART_BYTES:-15000000}" ]; then
    rm -rf "$OUT/.parts" && mkdir "$OUT/.parts" \
      && split -b "${PACK_PART_BYTES:-15000000}" "$OUT/$name" "$OUT/.parts/$name.part" \
      && rm -f "$OUT/$name".part* && mv "$OUT"/.parts/* "$OUT"/ \
      && rm -rf "$OUT/.parts" "$OUT/$name"
  else
    rm -f "$OUT/$name".part*
  fi
}
# $RUNS' CSVs, JSONs, logs and texts under 4 MB (not checkpoints), warm starts, exported params,
# each workdir's newest figure, as $OUT/runs.tar.gz. Written beside it and then renamed, so a pack
# cut off mid-tar leaves the last whole tarball in place. (tar's nonzero exit for a log that grew
# while it read, as logs do in a timed pack mid-run, still gives a usable tarball: it is renamed.)
pack_runs_tarball() {
  local list
  list=$(mktemp /tmp/pack.list.XXXXXX)
  (cd "$RUNS" && find . \( -name "*.csv" -o -name "*.json" -o -name "*.log" -o -name "*.txt" \) \
     -not -path "*/checkpoints/*" -size -4M -print > "$list"
   ls warm_starts/*.npz exports/*/params.npz sweeps/*/*/seed_*/warm_start.npz 2>/dev/null >> "$list"
   # A finished study run's DONE (JSON, no extension: packs before session 50 left it behind,
   # and the carried root then could not tell the run had finished).
   find sweeps -name DONE -print 2>/dev/null >> "$list"
   for d in */figures; do ls "$d"/*.png 2>/dev/null | tail -1; done >> "$list"
   ls suite_figures/*.png 2>/dev/null >> "$list"
   # Logs over 4 MB (MuJoCo Warp repeats its solver-iteration warning) travel without it.
   for f in $(find . -name "*.log" -size +4M -not -name "*.filtered.log"); do
     grep -v -E "iterations limit reached|To disable the print warning" "$f" | tail -c 2000000 \
       > "${f%.log}.filtered.log" && echo "${f%.log}.filtered.log" >> "$list"
   done
   tar czf "$OUT/runs.tar.gz.partial" -T "$list"
   mv "$OUT/runs.tar.gz.partial" "$OUT/runs.tar.gz")
  rm -f "$list"
  # (session 37's seven study runs packed 26.5 MB)
  return_in_parts runs.tar.gz
}
run_stage() {
  local stage=$1 pids
  case $stage in
    env)
      for impl in ${IMPLS:-warp jax}; do for n in 4096 8192; do
        timeout 300 python3 experiments/benchmark_env.py --impl=$impl --num_envs=$n --steps=${STEPS:-40} \
          --json_out="$OUT/bench_env.jsonl" 2>&1 | grep -v -E "^Module|took .* ms" | tail -3
      done; done ;;
    experts)
      timeout 400 python3 experiments/rollout.py --num_envs=64 --impl=${EXPERT_IMPL:-warp} --gif='' \
        --json_out="$OUT/experts.json" 2>&1 | grep -v -E "^Module|took .* ms|rollout:" | tail -5 ;;
    render)
      if [ -f experiments/benchmark_render.py ]; then
        for backend in ${RENDER_BACKENDS:-jax warp}; do for cams in front_left front_left,front_right,back_left; do
          for n in 4096 8192; do
            timeout 240 python3 experiments/benchmark_render.py --backend=$backend --num_envs=$n \
              --image_size=64 --cameras=$cams 2>&1 | grep -v -E "^Module|took .* ms" \
              | tee -a "$OUT/bench_render.log" | tail -4
          done; done; done
      fi ;;
    agents)
      pids=()
      for task in ${TASKS:-lift}; do
        # A new workdir starts from $WARM_START_DIR/agent_<task>.npz where that exists (the
        # warm start an earlier visit's pack exported; a workdir with a checkpoint resumes).
        local warm=""
        [ -n "${WARM_START_DIR:-}" ] && [ -f "$WARM_START_DIR/agent_$task.npz" ] \
          && warm="--warm_start=$WARM_START_DIR/agent_$task.npz" && echo "agent_$task: $warm"
        # AGENT_FLAGS_<task> (e.g. AGENT_FLAGS_push="--override=scheduler_temperature=0.5"):
        # more train_agent flags for that task's run alone, after $AGENT_FLAGS.
        local own_flags="AGENT_FLAGS_$task"
        # --stop_after_s counts from the run's launch (build and compile included, since session
        # 24); the margin over AGENT_S covers the imports, the last chunk and the final save.
        XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.75} timeout $(( ${AGENT_S:-300} + 300 )) \
          python3 experiments/train_agent.py --task=$task --inputs=state --num_envs=${AGENT_ENVS:-256} \
          --total_env_steps=1000000000 --workdir="$RUNS/agent_$task" --stop_after_s=${AGENT_S:-300} \
          --checkpoint_every_s=${AGENT_CKPT_S:-120} \
          --eval_every_chunks=${EVAL_EVERY:-5} --save_replay=false --progress=false \
          --override=updates_per_iteration=${UPDATES:-32} $warm ${AGENT_FLAGS:-} ${!own_flags:-} \
          > "$RUNS/agent_$task.log" 2>&1 &
        pids+=($!)
      done
      wait_all "${pids[@]}"; echo "agents rc=$?"
      for task in ${TASKS:-lift}; do bash tools/device/warp_loads.sh "$RUNS/agent_$task.log"; done
      pids=()
      # Three evaluations per task run at once (greedy, sampled actions, scheduled by the
      # learned SAC-Q table): each gets at most 0.3 of the GPU memory (two at
      # MEM_FRACTION=0.75 ran out of memory, H100, session 5), and an earlier visit's results
      # are removed first so that a failed evaluation cannot print them as this visit's.
      local eval_mem=${EVAL_MEM_FRACTION:-$(awk -v m="${MEM_FRACTION:-0.75}" 'BEGIN { print (m > 0.3) ? 0.3 : m }')}
      # AGENT_EVALS="" skips them (a call whose run the next call on the same machine resumes).
      local evals=${AGENT_EVALS-"eval_final:greedy eval_final_sampled:--sample_actions eval_final_scheduled:--scheduled"}
      # AGENT_EVALS_<task>: more name:flag evaluations for that task alone (run even where
      # AGENT_EVALS is ""), e.g. AGENT_EVALS_push="eval_green_first:--schedule=reach_green,match_positions".
      task_evals() { local own="AGENT_EVALS_$1"; echo $evals ${!own:-}; }
      for task in ${TASKS:-lift}; do
        for e in $(task_evals $task); do
          rm -f "$RUNS/agent_$task/${e%%:*}.json"
          local flag=${e#*:}; [ "$flag" = greedy ] && flag=""
          XLA_PYTHON_CLIENT_MEM_FRACTION=$eval_mem timeout 150 python3 experiments/evaluate.py \
            --workdir="$RUNS/agent_$task" --num_envs=${EVAL_ENVS:-256} --all_tasks=false $flag \
            --output="$RUNS/agent_$task/${e%%:*}.json" > "$RUNS/agent_${task}_${e%%:*}.log" 2>&1 &
          pids+=($!)
        done
      done
      wait_all "${pids[@]}"
      for task in ${TASKS:-lift}; do
        echo "== $task"; tail -2 "$RUNS/agent_$task/chunks.csv"
        for e in $(task_evals $task); do e=${e%%:*}; echo "-- $e"
          if [ -f "$RUNS/agent_$task/$e.json" ]; then
            grep -E "\"(success_rate|success_any_rate|success_tail_rate|final_main_reward|main_return|env_steps)\"" "$RUNS/agent_$task/$e.json"
          else echo "no $e.json: the evaluation failed (agent_${task}_$e.log)"; fi
        done
      done ;;
    popbench)
      # Training throughput alone and as populations (train_agent --num_seeds): $POP_SIZES.
      XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.75} timeout ${POP_TIMEOUT:-400} \
        python3 experiments/benchmark_agent.py --task=${POP_TASK:-lift} --num_seeds=${POP_SIZES:-1,4} \
        --chunks=${POP_CHUNKS:-2} --override=updates_per_iteration=${UPDATES:-32} \
        --json_out="$OUT/bench_agent.jsonl" ${POP_FLAGS:-} 2>&1 | grep -v -E "$WARP_NOISE" | tail -8 ;;
    learnerbench)
      # The learner update alone per head count K and E-step sample count ($LB_TASKS, $LB_SAMPLES).
      XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.75} timeout ${LB_TIMEOUT:-300} \
        python3 experiments/benchmark_learner.py --task=${POP_TASK:-lift} \
        --num_tasks=${LB_TASKS:-0,5,33} --num_samples=${LB_SAMPLES:-20} \
        --json_out="$OUT/bench_learner.jsonl" ${LB_FLAGS:-} 2>&1 | grep -v -E "$WARP_NOISE" | tail -12 ;;
    dataset)
      timeout ${DS_TIMEOUT:-200} python3 experiments/generate_dataset.py --out_dir="$RUNS/dataset" \
        --num_episodes=${DS_EPISODES:-300} --num_envs=${DS_ENVS:-300} --preview_frames=0 \
        --progress=false --json_out="$RUNS/dataset_summary.json" ${DS_FLAGS:-} 2>&1 | tail -2 ;;
    reps)
      pids=()
      local models=${REP_MODELS:-beta_vae_entangled beta_vae_disentangled monet transporter}
      # An item of $REP_MODELS is a model name, optionally with flags of train_representation.py:
      # "beta_vae_disentangled:beta=4" trains with --beta=4 in $RUNS/rep_beta_vae_disentangled_beta4.
      for item in $models; do
        model=${item%%:*}; w=$(rep_workdir "$item")
        XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.75} timeout $(( ${REP_S:-300} + 150 )) \
          python3 experiments/train_representation.py --model=$model --size=${REP_SIZE:-full} \
          --dataset_dir="$RUNS/dataset" --workdir="$RUNS/$w" --steps=${REP_STEPS:-1000000} \
          --stop_after_s=${REP_S:-300} --figure_every=${REP_FIGURE_EVERY:-5000} \
          --steps_per_call=${REP_STEPS_PER_CALL:-10} --eval_every_s=${REP_EVAL_EVERY_S:-60} \
          ${REP_FLAGS:-} $(rep_flags "$item") \
          > "$RUNS/$w.log" 2>&1 &
        pids+=($!)
      done
      wait_all "${pids[@]}"; echo "reps rc=$?"
      pids=()
      for item in $models; do
        model=${item%%:*}; w=$(rep_workdir "$item")
        ( XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.75} timeout ${REP_EVAL_TIMEOUT:-240} \
            python3 experiments/evaluate_representation.py --workdir="$RUNS/$w" \
            --num_frames=${REP_EVAL_FRAMES:-2048} ${REP_EVAL_FLAGS:-} > "$RUNS/${w}_eval.log" 2>&1
          # Small / Medium ranges of the one shared model; a per-size model has only its own.
          case $model in beta_vae_disentangled|monet|transporter) sizes=${RANGE_SIZES:-small medium} ;;
                         *) sizes=$(echo "$item" | sed -n 's/.*[:,]size=\([a-z]*\).*/\1/p')
                            sizes=${sizes:-${REP_SIZE:-full}} ;; esac
          # The models' own share of the GPU, since they run beside each other; logs in the eval's.
          for size in $sizes; do
            RANGE_MEM_FRACTION=${MEM_FRACTION:-0.75} RANGE_TIMEOUT=120 \
              RANGE_BATCHES=${RANGE_BATCHES:-100} range_job $model $size "$RUNS/$w" "$RUNS/${w}_eval.log"
          done ) &
        pids+=($!)
      done
      wait_all "${pids[@]}"
      python3 experiments/plot_representation.py --out="$RUNS/suite_figures/representation_bars" \
        --workdirs=$(for m in $models; do
                       w=$(rep_workdir "$m"); [ -d "$RUNS/$w" ] && printf "%s," "$RUNS/$w"; done | sed 's/,$//') \
        2>&1 | tail -2
      for item in $models; do
        w=$(rep_workdir "$item")
        echo "== $item"; tail -c 300 "$RUNS/$w.log"; echo
        grep -v -E "^Module|took .* ms|^I1|embedding range" "$RUNS/${w}_eval.log" | tail -30
      done ;;
    untrained_ranges)
      # Embedding ranges of the untrained models (colour segmentation: one model; random
      # projection: one per size) on this visit's dataset, where run_sweep.py looks for them
      # ($RUNS/representations/<name>[_<size>]); the pack keeps them for later visits (REPS_FROM).
      pids=()
      for size in ${RANGE_SIZES:-small medium}; do
        for d in colour_segmentation random_projection_$size; do
          range_job "${d%_$size}" "$size" "$RUNS/representations/$d" &
          pids+=($!)
        done
      done
      wait_all "${pids[@]}"; echo "untrained_ranges rc=$?"
      tail -n 2 "$RUNS"/representations/*/range_*.log ;;
    share_probe)
      # $PROBE_JOBS (default 7) processes at once, each with the memory share a study's job gets
      # (run_sweep.memory_share; PROBE_FRACTION sets XLA_PYTHON_CLIENT_MEM_FRACTION instead, and
      # an XLA_PYTHON_CLIENT_* setting of ours is kept), build the lift env, step it and hold
      # 256 MiB for $PROBE_HOLD_S s (tools/device/share_probe.py): whether a study's jobs fit.
      n=${PROBE_JOBS:-7}
      echo "share_probe: $n jobs at once, MPS=${MPS:-0}," \
        "warp $(python3 -c 'import warp' 2>/dev/null && echo installed || echo absent)"
      pids=()
      for k in $(seq 1 "$n"); do
        ( [ -n "${PROBE_FRACTION:-}" ] && export XLA_PYTHON_CLIENT_MEM_FRACTION=$PROBE_FRACTION
          exec timeout ${PROBE_TIMEOUT:-240} python3 tools/device/share_probe.py "$k" "$n" \
            ${PROBE_HOLD_S:-20} ${PROBE_ENVS:-256} ) > "$RUNS/share_probe_$k.log" 2>&1 &
        pids+=($!)
      done
      wait_all "${pids[@]}"; echo "share_probe rc=$?"
      for k in $(seq 1 "$n"); do
        grep -h "^probe " "$RUNS/share_probe_$k.log" || echo "probe $k: no result line (see $RUNS/share_probe_$k.log)"
      done | tee "$RUNS/share_probe.txt"
      nvidia-smi --query-gpu=memory.used,memory.total --format=csv 2>/dev/null | tail -1 ;;
    study)
      # $STUDY_FLAGS: more train_agent flags for every run (e.g. "--eval_every_chunks=6"; since
      # session 11 train_agent's default is the 32 updates per iteration lift learned with).
      # $STUDY_ENVS: parallel envs per run in place of the sweep's (wide acting: STUDY_ENVS=1024
      # STUDY_FLAGS=--override=unroll_length=4; a slice's runs share one shape, so a new root).
      # A slice of the paper's studies ($STUDY, e.g. scheduling:lift or inputs:lift:small, or
      # several comma-separated: inputs:lift:small,aux_tasks:lift:small, one queue) with
      # $STUDY_SEEDS seeds (from $STUDY_FIRST_SEED; STUDY_POPULATION=1: a run's seeds as one
      # program), $STUDY_PARALLEL runs at once, each $STUDY_STEPS env steps or
      # $STUDY_RUN_S seconds (an unfinished run resumes in a later call on the same machine;
      # sweep checkpoints are too big to pack), on the models the
      # reps stage trained ($RUNS/rep_<model>, linked as <root>/<name>[_<size>]).
      # LINK_<model>=<workdir> picks another workdir for a model (e.g. the beta sweep's best:
      # LINK_beta_vae_disentangled=rep_beta_vae_disentangled_beta4).
      mkdir -p "$RUNS/representations"
      # STUDY_CARRIED (e.g. docs/studies): earlier visits' runs, folded in by
      # experiments/collect_sweep.py; unfinished ones start from their warm starts there.
      # REPS_FROM (e.g. docs/representations): an earlier visit's exports stand in for the
      # models this visit did not train (rep_<...> as $RUNS/rep_<...>, others, such as the
      # untrained models' ranges, as $RUNS/representations/<name>).
      for d in ${REPS_FROM:+$REPS_FROM/*/}; do
        d=$(cd "$d" && pwd); n=$(basename "$d")
        case $n in rep_*) [ -e "$RUNS/$n" ] || ln -sfn "$d" "$RUNS/$n" ;;
                   *) [ -e "$RUNS/representations/$n" ] || ln -sfn "$d" "$RUNS/representations/$n" ;; esac
      done
      for m in beta_vae_disentangled monet transporter; do
        link="LINK_$m"; w=${!link:-rep_$m}
        [ -d "$RUNS/$w" ] && ln -sfn "../$w" "$RUNS/representations/$m"
      done
      [ -d "$RUNS/rep_beta_vae_entangled" ] && \
        ln -sfn ../rep_beta_vae_entangled "$RUNS/representations/beta_vae_entangled_${REP_SIZE:-full}"
      for size in small medium full; do   # per-size models: REP_MODELS="beta_vae_entangled:size=small"
        [ -d "$RUNS/rep_beta_vae_entangled_size$size" ] && \
          ln -sfn "../rep_beta_vae_entangled_size$size" "$RUNS/representations/beta_vae_entangled_$size"
      done
      # Embedding ranges that the slice's generated tasks need and lack (run_sweep.py lists them:
      # colour segmentation and random projection are untrained, so only this stage computes
      # theirs), computed on the dataset.
      pids=()
      if ! python3 experiments/run_sweep.py --sweep=${STUDY:-scheduling:lift} \
           --representation_root="$RUNS/representations" --missing_ranges > /tmp/missing_ranges.txt; then
        echo "run_sweep.py --missing_ranges failed" >&2; : > /tmp/missing_ranges.txt
      fi
      while read -r m size d; do
        [ -n "$m" ] || continue
        range_job "$m" "$size" "$d" &
        pids+=($!)
      done < /tmp/missing_ranges.txt
      wait_all "${pids[@]}" || echo "an embedding range failed (representations/*/range_*.log)"
      local study_t0=$SECONDS study_timeout=${STUDY_TIMEOUT:-480} study_run_s=${STUDY_RUN_S:-400}
      study_sweep "$study_timeout" "$study_run_s" "$RUNS/study.log"
      echo "run_sweep rc=$?"; tail -20 "$RUNS/study.log"
      # Under MPS a job that fails can take the MPS server, and every other job, with it
      # (session 37). If any job failed and at least STUDY_MPS_RETRY_S s are left of both the
      # stage's timeout and the jobs' own stop, MPS stops and the sweep goes on without it (the
      # failed runs again, the others resume).
      local gone=$((SECONDS - study_t0))
      local left=$((study_timeout - gone)) run_left=$((study_run_s - gone))
      if [ "${MPS:-0}" = 1 ] && [ "${STUDY_MPS_FALLBACK:-1}" = 1 ] && \
         grep -q -E "^sweep .* [1-9][0-9]* failed" "$RUNS/study.log" && \
         [ "$left" -ge "${STUDY_MPS_RETRY_S:-120}" ] && [ "$run_left" -ge "${STUDY_MPS_RETRY_S:-120}" ]; then
        echo "study: jobs failed under MPS; MPS off, the sweep again for its last $left s"
        echo quit | nvidia-cuda-mps-control; MPS=0 mps_started=0
        unset CUDA_MPS_PIPE_DIRECTORY CUDA_MPS_LOG_DIRECTORY
        # The failed jobs' memory must be free before the rerun starts (up to 30 s, taken from
        # the rerun's time).
        local waited_from=$SECONDS
        wait_gpu_idle 30
        left=$((left - (SECONDS - waited_from))) run_left=$((run_left - (SECONDS - waited_from)))
        study_sweep "$left" "$run_left" "$RUNS/study_no_mps.log"
        echo "run_sweep (no MPS) rc=$?"; tail -20 "$RUNS/study_no_mps.log"
      fi
      # (a figure per slice: STUDY may list several, comma-separated, as one queue of jobs)
      local slice
      for slice in $(echo "${STUDY:-scheduling:lift}" | tr , ' '); do
        python3 experiments/plot.py --root="$RUNS/sweeps" --sweep="$slice" \
          --out="$RUNS/suite_figures/$(echo "$slice" | tr : _)" 2>&1 | tail -3
      done ;;
    unpack)
      # Checkpoints a previous visit packed ($OUT/ckpts.tar.gz.part*), carried back as
      # $CKPT_PARTS_DIR (default runs/carry, git-ignored; several dirs separated by spaces):
      # restored under $RUNS to resume.
      # Compile caches: one cache.tar.gz, or the parts a pack split it into, which may be
      # carried one directory per call (too big for one): the parts of all the directories are
      # joined in the order of their names.
      local parts found=0 cache_parts=()
      for parts in ${CKPT_PARTS_DIR:-runs/carry}; do
        local ckpts=0 cache=0; compgen -G "$parts/ckpts.tar.gz.part*" > /dev/null && ckpts=1
        compgen -G "$parts/cache.tar.gz.part*" > /dev/null && cache=1 && cache_parts+=("$parts"/cache.tar.gz.part*)
        if [ -f "$parts/cache.tar.gz" ]; then
          cache=1
          cat "$parts/cache.tar.gz" | tar xz -C "$RUNS" && echo "compile caches restored from $parts:" \
            && du -sh "$RUNS"/cache/* 2>/dev/null
        fi
        if [ $ckpts = 0 ] && [ $cache = 0 ]; then
          echo "no $parts/ckpts.tar.gz.part* or $parts/cache.tar.gz(.part*) to restore" >&2; continue
        fi
        found=1
        if [ $ckpts = 1 ]; then
          cat "$parts"/ckpts.tar.gz.part* | tar xz -C "$RUNS" && echo "restored from $parts:" && ls "$RUNS"
        fi
      done
      if [ ${#cache_parts[@]} -gt 0 ]; then
        local sorted_parts
        mapfile -t sorted_parts < <(for f in "${cache_parts[@]}"; do echo "$(basename "$f") $f"; done | sort | cut -d' ' -f2-)
        # (unpacked aside first: a broken join leaves no truncated cache entry behind)
        local aside; aside=$(mktemp -d)
        if cat "${sorted_parts[@]}" | tar xz -C "$aside"; then
          mkdir -p "$RUNS" && cp -a "$aside"/. "$RUNS"/ \
            && echo "compile caches restored from ${#sorted_parts[@]} part(s):" && du -sh "$RUNS"/cache/* 2>/dev/null
        else
          echo "the compile cache's ${#sorted_parts[@]} part(s) do not unpack (one missing?): ${sorted_parts[*]}" >&2
          found=0
        fi
        rm -rf "$aside"
      fi
      [ $found = 1 ] ;;
    pack)
      # The measurements first: the exports below take a few seconds each (a python process
      # apiece), and a timed pack cut off among them (session 35: 20 s before the limit was too
      # little for one agent and six models) still returns what the stages measured.
      pack_runs_tarball
      # Warm starts (a few MB each, small enough for git) of every agent workdir's newest
      # checkpoint, on the CPU so as not to take GPU memory from runs still going.
      if [ "${PACK_WARM_STARTS:-1}" = 1 ] && [ -f experiments/export_warm_start.py ]; then
        # All at once (CPU cores): one after another, session 41's two (stack, push) took the
        # last 40 s of a call, and its final pack was cut off before the second.
        pids=()
        for c in "$RUNS"/agent_*/checkpoints; do
          [ -d "$c" ] || continue
          w=$(basename "$(dirname "$c")")
          ( JAX_PLATFORMS=cpu timeout 120 python3 experiments/export_warm_start.py \
              --workdir="$RUNS/$w" --out="$RUNS/warm_starts/$w.npz" 2>&1 | tail -1 ) &
          pids+=($!)
        done
        wait_all "${pids[@]}"
        # Study runs: <workdir>/warm_start.npz, for experiments/collect_sweep.py and a later
        # visit's run_sweep --carried_root (STUDY_CARRIED); several at once (CPU cores).
        pids=()
        for c in "$RUNS"/sweeps/*/*/seed_*/checkpoints; do
          [ -d "$c" ] || continue
          ( JAX_PLATFORMS=cpu timeout 120 python3 experiments/export_warm_start.py \
              --workdir="$(dirname "$c")" 2>&1 | tail -1 ) &
          pids+=($!)
          [ ${#pids[@]} -ge ${PACK_EXPORT_JOBS:-8} ] && { wait_all "${pids[@]}"; pids=(); }
        done
        wait_all "${pids[@]}"
      fi
      # Exports of the trained representations (float16 params, meta, ranges; a few MB, for git:
      # docs/representations/, which a later visit's study stage takes as REPS_FROM), and the
      # ranges of the untrained ones (untrained_ranges or the study stage computed them).
      if [ "${PACK_REPS:-1}" = 1 ]; then
        for c in "$RUNS"/rep_*/checkpoints; do
          [ -d "$c" ] && [ ! -L "$(dirname "$c")" ] || continue
          w=$(basename "$(dirname "$c")")
          JAX_PLATFORMS=cpu timeout 120 python3 experiments/export_representation.py \
            --workdir="$RUNS/$w" --out_dir="$RUNS/exports/$w" 2>&1 | tail -1
        done
        for d in "$RUNS"/representations/*/; do
          [ -d "$d" ] && [ ! -L "${d%/}" ] && compgen -G "$d/range_*.json" > /dev/null || continue
          mkdir -p "$RUNS/exports/$(basename "$d")" && cp "$d"/range_*.json "$RUNS/exports/$(basename "$d")/"
        done
      fi
      pack_runs_tarball
      (cd "$RUNS"
       # The newest checkpoint of each workdir in one tarball, split in 15 MB parts (to resume
       # in a later session: cat the parts | tar xz under runs/device/, then name
       # runs/device/<workdir> in the device call's carry).
       if [ "${PACK_CHECKPOINTS:-1}" = 1 ]; then
         local list; list=$(mktemp)  # (its own: two suites may pack at once on one machine)
         for c in */checkpoints; do
           w=${c%/checkpoints}; last=$(ls "$c" | grep -E "^[0-9]+$" | sort -n | tail -1)
           [ -n "$last" ] && echo "$c/$last" >> "$list" && ls "$w"/*.json >> "$list" 2>/dev/null
         done
         # (an earlier pack's parts go first: a smaller tarball would leave a stale last part)
         [ -s "$list" ] && rm -f "$OUT"/ckpts.tar.gz.part* \
           && tar czf - -T "$list" | split -b 15000000 - "$OUT/ckpts.tar.gz.part"
         rm -f "$list"
       fi
       # Compile caches (Warp's generated sources stay behind: its binaries and metadata
       # suffice), in parts when big (session 41, H200: stack and push, 22.4 MB packed).
       if [ "${PACK_CACHE:-1}" = 1 ] && [ -d cache ]; then
         # (tar's status is not checked: a kernel cache written while it reads still packs)
         # (PACK_CACHE_DIRS=cache/jax: XLA's programs alone, where Warp's kernels travel
         # built ahead of time anyway)
         local packed; packed=$(mktemp)
         tar czf "$packed" --exclude="*.cu" --exclude="*.cpp" ${PACK_CACHE_DIRS:-cache}
         # Only where the return has room beside what is in $OUT already (the device tool
         # returns at most OUT_MAX_FILES files and OUT_MAX_BYTES together, and leaves out
         # what is over: never the runs' tarball for a cache), with OUT_RESERVE_BYTES spare
         # for the logs that grow after the pack.
         local size parts have_files have_bytes
         size=$(stat -c %s "$packed"); parts=$(( (size + ${PACK_PART_BYTES:-15000000} - 1) / ${PACK_PART_BYTES:-15000000} ))
         have_files=$(find "$OUT" -maxdepth 1 -type f ! -name 'cache.tar.gz*' | wc -l)
         have_bytes=$(find "$OUT" -maxdepth 1 -type f ! -name 'cache.tar.gz*' -printf '%s\n' | awk '{s += $1} END {print s + 0}')
         if [ $((have_files + parts)) -gt "${OUT_MAX_FILES:-8}" ] || \
            [ $((have_bytes + size + ${OUT_RESERVE_BYTES:-2000000})) -gt "${OUT_MAX_BYTES:-67108864}" ]; then
           rm -f "$packed" "$OUT"/cache.tar.gz*
           echo "compile caches: $(du -sh cache | cut -f1), $size bytes packed in $parts part(s): left behind, no room beside the $have_files files ($have_bytes bytes) in \$OUT (the return takes ${OUT_MAX_FILES:-8} files, ${OUT_MAX_BYTES:-67108864} bytes)"
         else
           chmod 644 "$packed" && mv "$packed" "$OUT/cache.tar.gz" && return_in_parts cache.tar.gz \
             && echo "compile caches: $(du -sh cache | cut -f1), returned as $(cd "$OUT" && ls cache.tar.gz* | tr '\n' ' ')"
         fi
       fi)
      ls -la "$OUT" ;;
    *) echo "unknown stage $stage" >&2; return 2 ;;
  esac
}
# PACK_AT="S1 S2 ...": at each of these seconds after the start, if the stages are still
# running, pack what is there (a call that outruns its limit still returns $OUT; each pack, and
# the final one, replaces the last). A single S above 320 also packs at S-160 (PACK_EARLY=0: only
# at S): a call's limit is below its timeout when the session's device time runs short.
if [ -n "${PACK_AT:-}" ]; then
  pack_times=$PACK_AT
  if [ "$(echo $PACK_AT | wc -w)" = 1 ] && [ "$PACK_AT" -gt 320 ] && [ "${PACK_EARLY:-1}" = 1 ]; then
    pack_times="$(( PACK_AT - 160 )) $PACK_AT"
  fi
  # A timed pack and stop_pack_timer both claim this directory (mkdir is atomic) before they go
  # on: whichever comes second waits (stop) or gives up (the timer), so a pack due in the instant
  # the stages end never starts only to be cut off. Per call: tests run suites at once.
  PACK_CLAIM=$(mktemp -u /tmp/pack_at.claim.XXXXXX)
  : > "$RUNS/pack_at.log"   # this call's packs only (RUNS stays on a warm machine)
  ( t0=$(date +%s)
    for t in $pack_times; do
      wait_s=$(( t0 + t - $(date +%s) )); [ "$wait_s" -gt 0 ] && sleep "$wait_s"
      mkdir "$PACK_CLAIM" 2>/dev/null || exit 0   # the stages are done: their pack comes next
      echo "== pack at ${t} s" >> "$RUNS/pack_at.log"; run_stage pack >> "$RUNS/pack_at.log" 2>&1
      rmdir "$PACK_CLAIM"
    done ) 2>/dev/null &   # (its stderr is the "Terminated" of a sleep that stop_pack_timer ends)
  PACK_AT_PID=$!
fi
stop_pack_timer() {   # let a timed pack under way finish; cancel the later ones
  [ -n "${PACK_AT_PID:-}" ] || return 0
  until mkdir "$PACK_CLAIM" 2>/dev/null; do sleep 1; done   # a pack under way finishes first
  # Holding the claim, no later pack can start, so the order of these kills no longer matters
  pkill -P "$PACK_AT_PID" 2>/dev/null; kill "$PACK_AT_PID" 2>/dev/null
  wait "$PACK_AT_PID" 2>/dev/null   # reaped here: no job line for it either
  rmdir "$PACK_CLAIM"
  PACK_AT_PID=
}
# A stage list item "a+b" runs stages a and b at once (their output goes to $RUNS/stage_<x>.log,
# printed when both are done); items run one after another.
for item in $STAGES; do
  if [[ $item == *+* ]]; then
    spids=()
    for stage in ${item//+/ }; do
      run_stage "$stage" > "$RUNS/stage_$stage.log" 2>&1 &
      spids+=($!)
    done
    wait_all "${spids[@]}"
    for stage in ${item//+/ }; do echo "=== stage $stage"; cat "$RUNS/stage_$stage.log"; done
  else
    [ "$item" = pack ] && stop_pack_timer   # (two packs at once would write $OUT together)
    run_stage "$item"
  fi
done
stop_pack_timer
exit 0
