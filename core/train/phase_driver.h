// phase_driver.h: the generic training loop of one phase (pretrain, stage1, stage2) around any
// model that can build its loss on a tape (StepModel), with logging, checkpoints, vis, plots, a
// progress bar, exact resume and a Ctrl-C that stops cleanly.
//
// Iterations: TrainState::iter counts optimizer steps over the whole run (it carries over from
// phase to phase, as the reference's total_iter). A phase covers [phase_begin, phase_begin +
// phase.iterations); step() receives the global iteration (context().phase_begin gives the
// phase-local one for schedules). A checkpoint at iter k holds the state after k steps.
//
// One step: B clips from the loader -> stack_clips -> model.step(tape, batch, iter) -> backward ->
// (optional clipping) -> Adam. Parameters are trained by the phase's `trainable`: "all", or a
// comma-separated list of name prefixes ("articulation" for the released stage 1, "vae" for
// stage 2); everything else is frozen for the phase and the freeze is undone when it returns.
// Every log_every steps a LogRecord goes to log.jsonl; every vis_every steps the model is asked
// for images (context().want_vis) and they are tiled into vis/<phase>_<iter>.png; every
// checkpoint_every steps, at the end of the phase, at max_steps and on SIGINT a checkpoint is
// written and plots/losses.png is redrawn from the log.
//
// Resume (options.resume): the newest complete checkpoint (checkpoints.h) is loaded. Parameters
// under the phase's trainable prefixes that the file lacks keep their seeded values (a stage-2
// model's "vae" starting from a stage-1 checkpoint); anything else missing is an error. If it lies
// inside this phase, parameters, Adam state and RNG are restored and the loop continues at its
// iteration, skipping the clips the loader already gave (the loader must have been made with the
// same options and seed, so the data order is the same); log lines after it are dropped. A
// checkpoint from before this phase restores parameters and RNG only (a new phase has a new
// optimizer); one at or after the phase's end restores parameters and returns at once. The
// result is bit-identical to an uninterrupted run with the same seed.
//
// Data parallel (options.comm, communicator.h): every rank calls run_phase with the same
// arguments. A global batch is size() * phase.batch clips in the single-process order; rank r
// takes clips [r*B, (r+1)*B) of it. After backward the gradient buffer (one contiguous block) is
// summed with one all-reduce and divided by size(), so every rank applies the same Adam step.
// Rank 0 alone writes the run directory (log, vis, plots, checkpoints; the other ranks pass
// run = nullptr); on resume every rank reads the checkpoint itself and they check that they found
// the same one. Logged losses are the mean over all ranks. Every rank draws the whole global
// batch from its loader and drops the other ranks' clips (simple, and the order cannot drift;
// the cost is loading N times the clips). All ranks share the run's RNG sequence, so they draw
// the same grid jitter as one process would; a model that draws its own samples
// (reads_batches() false) instead gets a generator per (seed, iteration, rank), or every rank
// would train on the same samples.
// Deterministic mode (options.deterministic): each clip is its own micro-batch (so no op reduces
// across the clips of a batch) with a generator derived from (train.seed, iteration, global
// clip index) instead of the run's RNG; the micro-batch gradients are gathered and summed in
// global order in double, then divided by the global batch. The parameters after N steps are then
// the same bits for any split of the same global batch over ranks (np 2 x batch 1 = np 1 x batch 2).
// Losses are means over the frames of a batch, so the mean of the micro-batch gradients is the
// batch's gradient; only the randomness differs from non-deterministic mode (one grid jitter per
// clip instead of per batch).
//
// Non-finite loss or gradient: the step is skipped (no update, logged with "skipped"); after
// max_nonfinite in a row the phase throws pony::Error naming the term.
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "autodiff/tape.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/progress.h"
#include "core/model/model_types.h"
#include "core/train/image_grid.h"
#include "core/train/run_dir.h"
#include "nn/optim.h"
#include "nn/params.h"

namespace pony::train {

class Communicator;  // communicator.h

struct StepResult {
  Var total;                                          // scalar loss on the tape
  std::vector<std::pair<std::string, double>> terms;  // logged beside "total" (e.g. LossResult::terms)
  std::vector<VisImage> vis;                          // written when context().want_vis
};

struct StepContext {
  std::string phase;
  int64_t phase_begin = 0, phase_end = 0;
  bool want_vis = false;  // this step's images will be written
  Rng* rng = nullptr;     // the run's generator (saved in checkpoints): use it for all randomness
  // Where this batch's clips sit in the step's global batch (all ranks), for draws that spread over
  // the whole batch: every rank draws the same global permutation from `rng` and takes its slice.
  int64_t batch_offset = 0, global_batch = 0;  // in clips; 0: this batch is the whole batch
};

class StepModel {
 public:
  virtual ~StepModel();
  virtual ParamStore& params() = 0;
  // Builds this step's graph on `tape` (cleared by the caller) and returns the loss.
  virtual StepResult step(Tape& tape, const FrameBatch& batch, int64_t iter) = 0;
  // false: the model draws its own samples (stage 2 reads cached per-frame inputs), so the driver
  // loads no clips and step() gets a FrameBatch with only B and T (phase batch and frames) set.
  virtual bool reads_batches() const { return true; }
  // Called once per run_phase, after any checkpoint is loaded and before the first step, with
  // the phase's context; for work that depends on the loaded parameters (stage 2's input cache).
  // It must not draw from the context's RNG, or resume would no longer be bit-exact.
  virtual void prepare_phase() {}
  const StepContext& context() const { return context_; }
  void set_context(const StepContext& c) { context_ = c; }

 private:
  StepContext context_;
};

struct TrainState {
  int64_t iter = 0;  // optimizer steps done in the whole run
  Rng rng{0};
};

struct RunPhaseOptions {
  std::string phase = "pretrain";  // name in logs and checkpoints
  int64_t phase_begin = 0;         // global iteration at which this phase starts
  bool resume = false;
  int64_t max_steps = -1;          // stop after this many steps of this call (and checkpoint); -1 = no limit
  double clip_grad_norm = 0;       // > 0: clip the global gradient norm
  int max_nonfinite = 5;
  std::vector<ParamGroup> groups;  // per-prefix learning rates on top of phase.lr
  int vis_columns = 4;
  bool handle_sigint = true;       // install the SIGINT handler for the duration of the call
  data::Progress::Mode progress = data::Progress::Mode::kAuto;
  std::function<void(const std::string&)> on_message;  // warnings and notes; default stderr (rank 0 only)
  Communicator* comm = nullptr;    // data parallel across its ranks; nullptr: one process
  bool deterministic = false;      // fixed reduction order (see the header comment)
};

struct PhaseOutcome {
  int64_t iter = 0;         // TrainState::iter at return
  int64_t steps = 0;        // steps taken by this call
  int64_t skipped = 0;      // non-finite steps skipped
  bool interrupted = false; // SIGINT (or request_stop) ended it early
  bool finished = false;    // the phase's last iteration is done
  double last_loss = 0;     // total of the last step taken
  int64_t resumed_from = -1;  // iteration of the checkpoint resumed from, -1 if none
};

PhaseOutcome run_phase(StepModel& model, data::ClipLoader& loader, const config::PhaseConfig& phase,
                       const config::TrainConfig& train, RunDir& run, TrainState& state,
                       const RunPhaseOptions& options = {});
// The same for any rank of a data-parallel run: rank 0 passes its run directory, the others
// nullptr (they write nothing) and the run's checkpoints folder, which they read on resume.
PhaseOutcome run_phase(StepModel& model, data::ClipLoader& loader, const config::PhaseConfig& phase,
                       const config::TrainConfig& train, RunDir* run, const std::filesystem::path& checkpoints,
                       TrainState& state, const RunPhaseOptions& options);

// The SIGINT flag: set by the handler (or by request_stop, for embedders and tests); run_phase
// checks it before every step, checkpoints and returns with interrupted = true. It stays set
// until clear_stop_request(), so a caller running several phases stops them all.
void request_stop();
void clear_stop_request();
bool stop_requested();

// The loader options a phase needs (frames, flip, seed) for a dataset of `image_size`.
data::LoaderOptions phase_loader_options(const config::PhaseConfig& phase, const config::TrainConfig& train,
                                         int image_size);

}  // namespace pony::train
