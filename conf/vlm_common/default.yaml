# Settings shared by the autoregressive VLM reward models (conf/rm/{qwen25vl,gemma3,...}.yaml pull
# this in); each rm file then names its model and overrides what differs.
_target_: vlmrm_exp.rewards.vlm.model.VLMReward
# Which backend runs the model: vllm (a local OpenAI-compatible vLLM server) or transformers
# (in-process). Their own settings are the `vllm` and `transformers` nodes below. (scripted: the
# test model of rm=vlm_scripted, no VLM.)
backend: vllm
# absolute: one frame -> a number on the prompt's scale. relative: the frame `offset` steps
# back and the current one -> progress (+1) / no change (0) / regression (-1).
mode: absolute
offset: 1
# The prompt texts (conf/prompt/<env>.yaml, `vlm` section; prompt.style picks ours or the
# study's appendix text verbatim). Few-shot examples come from the few_shot group
# (conf/few_shot/<name>.yaml; few_shot=none is zero-shot).
prompt: ${prompt.vlm}
# Reward = the expected value from the answer's token log-probabilities instead of the
# generated number (smoother; same scale). Exact where the answers are few (relative mode's
# -1/0/1, integer scales of at most 201 values): sum over the allowed answers of p(answer) x
# value, p from the model's next-token distributions at every answer prefix worth following
# (extra forward passes / requests; on vLLM up to top_logprobs alternatives per prefix).
# Elsewhere (0..1 decimals, FetchReach's -320..0 pixels) an approximation: digit by digit along
# the generated answer, its sign and length taken as generated ("1" vs "10" is not weighed).
logprobs: false
# Answer that cannot be read as a number: `previous` (this env's previous reward) or a number.
fallback: previous
# Generation limit of forced answers; the forcing regex is bounded so this never cuts a number.
# Free-form answers (prompt.style=verbatim) take prompt.vlm.verbatim.max_tokens instead.
max_tokens: 8
# Write every prompt (text only) and raw answer to <run dir>/vlm_answers.jsonl.
log_answers: false
# Declared random-weight model (vlm_tiny only): `tiny` names the family built offline.
random_weights: false
tiny: null
tiny_dir: null
# The tiny model's image processor: small (16 tokens an image: short prompts, fast tests) or real
# (the released family's settings: Gemma-3 896 px, 256 tokens an image; Qwen2.5-VL's pixel limits).
tiny_processor: small
# The model's facts, from its model card and config.json (each rm file cites its source): what
# task=plan and rm.vllm.server.parallel=auto size the GPUs by, and what the prompt-length check
# counts image tokens with. The model itself never reads them. null: unknown (a model of your own:
# parallel=auto then starts one replica per GPU, and no length check runs before the server's).
card: null

# The vLLM backend (vlmrm_exp.rewards.vlm.vllm_backend.VLLMBackend): OpenAI-compatible server(s).
vllm:
  # One or more /v1 endpoints, balanced by requests in flight (data-parallel serving); an
  # endpoint that stops answering is skipped for a while and its requests retried elsewhere.
  endpoints: ["http://127.0.0.1:8000/v1"]
  # The model id the server serves, when it differs from rm.model (vllm serve --served-model-name).
  served_model_name: null
  # Requests in flight at once over all endpoints (all envs of a step go out together).
  concurrency: 64
  # Per request; a timed-out request is retried, so leave room for a loaded server.
  timeout_s: 120.0
  # Attempts after the first, waiting backoff_s, 2*backoff_s, ... (with jitter); then the answer
  # is an error (fallback reward), and if no endpoint answers /health the run stops cleanly.
  retries: 4
  backoff_s: 1.0
  # Start-up check of each endpoint (/health, /v1/models): fail within seconds when unreachable.
  connect_timeout_s: 5.0
  # Liveness, beside the requests: each endpoint's /health every health_interval_s; one silent for
  # dead_after_s (killed, hung) is taken as down at once and its requests cut, within ~dead_after_s
  # + 7 s. A slow server that still answers /health keeps timeout_s.
  health_interval_s: 2.0
  dead_after_s: 15.0
  # With no endpoint left: an autostarted server is restarted (server.restarts); one you started
  # is waited for up to wait_s; then the step is sent again. After that the run checkpoints and
  # exits 75 (a SLURM job requeues itself: task.checkpoint.requeues).
  wait_s: 300.0
  # The key of a server you started (vllm serve --api-key, or its VLLM_API_KEY), sent as
  # "Authorization: Bearer"; null: $VLLM_API_KEY if set, else none. Prefer the environment
  # variable: a key given here is written to the run's config.yaml. An autostarted server gets a
  # random key of its run instead (never logged): nothing else on the machine can use it.
  api_key: null
  # Alternatives per position read for the log-probability reward (rm.logprobs=true).
  top_logprobs: 10
  jpeg_quality: 90
  server:
    # Start `vllm serve` for the model at start-up (and stop it at exit); a server already
    # answering at host:port with this model is used as is. false: connect to rm.vllm.endpoints.
    autostart: true
    # Times a lost (killed, hung) autostarted server is started again on its port in one run.
    restarts: 3
    # null: `vllm` on PATH, else <repo>/.venv-vllm/bin/vllm (make vllm-cpu)
    executable: null
    host: 127.0.0.1
    # null: a free port
    port: 8000
    dtype: auto
    # The longest request (prompt + answer) the server takes; a longer one is refused when the
    # run starts (validate), with its numbers. null: the model's own context (rm.card.context).
    max_model_len: 8192
    max_num_seqs: null
    # null: vLLM's 0.9
    gpu_memory_utilization: null
    # Tensor x data parallel over the visible GPUs (CUDA_VISIBLE_DEVICES). auto: task=plan's layout
    # for rm.card: the smallest tensor-parallel group the weights fit in with room for the KV cache
    # of one max_model_len request, one data-parallel replica (its own prefix cache) per group;
    # refused in one line, naming the quantization that would fit, when none does. Or by hand:
    # {tensor: 2, data: 2}.
    parallel: auto
    # vllm serve --quantization: null (the checkpoint's dtype), fp8 or bitsandbytes (quantised as the
    # weights load), awq / gptq (rm.model must then be such a checkpoint); any other vLLM method
    # passes through with parallel set by hand.
    quantization: null
    # the few-shot prefix (images included) is computed once and reused by every request
    prefix_caching: true
    startup_timeout_s: 1800
    # extra environment variables for the server process
    env: {}
    # more `vllm serve` flags, e.g. [--enforce-eager] (parallelism and quantization have their keys)
    extra_flags: []

# The transformers backend (vlmrm_exp.rewards.vlm.transformers_backend.TransformersBackend).
transformers:
  # auto = cuda when present, else cpu
  device: auto
  # auto = bfloat16 on cuda, float32 on cpu
  dtype: auto
  # Conversations per generate call (a step's frames are split into chunks of this size).
  batch_size: 16
  # Restrict the generated tokens of forced answers to those that can spell a number (digits, '-',
  # '.', EOS); free-form answers (prompt.style=verbatim, no regex) are never restricted.
  constrain: true
