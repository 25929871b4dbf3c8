// stage2_model.cpp: stage 2's cached inputs and VAE step (see stage2_model.h).
#include "core/train/stage2_model.h"

#include <algorithm>
#include <sstream>
#include <string>

#include "autodiff/error.h"
#include "core/data/frame_tensors.h"
#include "autodiff/ops.h"
#include "core/model/posing.h"
#include "core/model/renderer.h"

namespace pony::train {

namespace {

// Copies `rows` rows of `src` (each `per` values) starting at row `from` into dst at row `to`.
void copy_rows(const Tensor& src, int64_t from, int64_t rows, Tensor& dst, int64_t to) {
  const int64_t per = src.numel() / std::max<int64_t>(src.shape()[0], 1);
  std::copy(src.data() + from * per, src.data() + (from + rows) * per, dst.data() + to * per);
}

}  // namespace

Tensor base_rest_bones(const PonymationModel& model, int64_t iter) {
  Tape tape;
  NoGradGuard ng;
  const ParamVars pv(tape);
  const ShapeModel& shape = model.shape();
  const BaseMesh base = shape.base.extract(pv, shape.grid_resolution(iter), 0.0);
  PONY_CHECK(base.num_vertices() > 0, "stage 2: the base shape's mesh is empty at iteration ", iter,
             " (the stage-1 checkpoint's SDF has no surface)");
  const Tensor v = base.vertices.value();
  SkeletonOptions so = shape.options().skeleton;
  so.attach_legs = iter >= shape.options().schedule.attach_legs_iter;
  const PosingState st = estimate_posing(v.reshaped(Shape{1, v.shape()[0], 3}), 1, 1, so);
  return st.rest_bones;
}

Stage2Inputs stage2_inputs(const PonymationModel& model, const FrameBatch& frames, const Tensor& rest_bones,
                           int64_t iter) {
  const int64_t N = frames.frames();
  const int64_t J = rest_bones.shape()[1];
  PONY_CHECK(N >= 1 && rest_bones.ndim() == 4 && rest_bones.shape()[0] == 1 && rest_bones.shape()[2] == 2 &&
                 rest_bones.shape()[3] == 3,
             "stage2_inputs: ", N, " frames and rest bones ", rest_bones.shape().str(), ", expected [1,J,2,3]");
  Tensor bones(Shape{N, J, 2, 3});
  for (int64_t n = 0; n < N; ++n) copy_rows(rest_bones, 0, 1, bones, n);
  Tape tape;
  NoGradGuard ng;
  const ParamVars pv(tape);
  const EncoderOutput e = encode(pv, model.encoder(), frames);
  const Viewpoint vp = predict_viewpoint(e.pose_raw, iter, model.viewpoint_config());
  const Tensor w2c = vp.w2c.value();
  const ArticulationNetwork& art = model.shape().articulation;
  Stage2Inputs out;
  out.bone_inputs = vae_bone_inputs(e.feat_key, e.tokens, bones, w2c, model.perspective(), art.options()).value();
  out.teacher = art.forward(pv, e.feat_key, e.tokens, bones, w2c, model.perspective()).value();
  return out;
}

Stage2Model::Stage2Model(const config::RunConfig& config, const data::DatasetIndex& index)
    : model_(config, /*dino_tokens=*/false, /*with_vae=*/true), index_(index) {
  // The cache holds the reconstruction's outputs: it is only valid while the reconstruction is frozen.
  std::stringstream ss(config.train.stage2.trainable);
  for (std::string prefix; std::getline(ss, prefix, ',');)
    PONY_CHECK(prefix.empty() || ParamStore::name_has_prefix(prefix, "vae"), "config train.stage2.trainable: \"",
               config.train.stage2.trainable, "\" trains '", prefix, "', expected only \"vae\" (stage 2 reads the ",
               "frozen reconstruction's cached predictions)");
  PONY_CHECK(!index_.sequences.empty(), "stage 2: dataset ", (index_.root / index_.split).string(),
             " has no sequences");
}

void Stage2Model::build_cache(int64_t iter, bool flip, int frames_per_pass) {
  PONY_CHECK(frames_per_pass >= 1, "stage 2: frames_per_pass must be at least 1");
  const int size = model_.config().render.image_size;
  const Tensor rest = base_rest_bones(model_, iter);
  Stage2Cache c;
  c.iter = iter;
  c.orientations = flip ? 2 : 1;
  struct Job {
    size_t sequence;
    int frame;
    bool flip;
  };
  std::vector<Job> jobs;
  for (int o = 0; o < c.orientations; ++o)
    for (size_t s = 0; s < index_.sequences.size(); ++s) {
      c.first_row.push_back(int64_t(jobs.size()));
      const int length = int(index_.sequences[s].frames.size());
      if (o == 0) c.length.push_back(length);
      for (int f = 0; f < length; ++f) jobs.push_back({s, f, o == 1});
    }
  const int64_t R = int64_t(jobs.size());
  data::FrameLoadOptions lo{size, /*features=*/true, /*ground_truth=*/false};
  for (int64_t first = 0; first < R; first += frames_per_pass) {
    const int64_t count = std::min<int64_t>(R - first, frames_per_pass);
    FrameBatch fb;
    fb.B = int(count);
    fb.T = 1;
    fb.H = fb.W = size;
    fb.rgb = Tensor(Shape{count, size, size, 3});
    fb.feat = Tensor(Shape{count, size, size, 16});
    const int64_t px = int64_t(size) * size;
    for (int64_t k = 0; k < count; ++k) {
      const Job& j = jobs[size_t(first + k)];
      const data::FrameFiles& files = index_.sequences[j.sequence].frames[size_t(j.frame)];
      data::FrameTensors t = data::load_frame(files, lo);
      PONY_CHECK(!t.feat.empty(), "stage 2: frame ", files.rgb.string(), " has no _feat16.png (the conv encoder reads it)");
      if (j.flip) data::flip_frame(t);
      std::copy(t.rgb.begin(), t.rgb.end(), fb.rgb.data() + k * px * 3);
      std::copy(t.feat.begin(), t.feat.end(), fb.feat.data() + k * px * 16);
    }
    const Stage2Inputs in = stage2_inputs(model_, fb, rest, iter);
    if (first == 0) {
      Shape bs = in.bone_inputs.shape(), ts = in.teacher.shape();
      bs.dims[0] = R;
      ts.dims[0] = R;
      c.bone_inputs = Tensor(bs);
      c.teacher = Tensor(ts);
    }
    copy_rows(in.bone_inputs, 0, count, c.bone_inputs, first);
    copy_rows(in.teacher, 0, count, c.teacher, first);
  }
  cache_ = std::move(c);
}

void Stage2Model::prepare_phase() {
  if (!render_losses()) build_cache(context().phase_begin, model_.config().train.stage2.flip);
}

StepResult Stage2Model::render_step(Tape& tape, const FrameBatch& batch, int64_t iter) {
  Rng* rng = context().rng;
  PONY_CHECK(rng != nullptr, "stage 2: the step context has no RNG");
  PONY_CHECK(batch.frames() > 0 && batch.rgb.numel() > 0, "stage 2 (render losses): the step got no frames");
  const ParamVars pv(tape);
  const ShapeModel& shape = model_.shape();
  const Perspective& persp = model_.perspective();
  const int B = batch.B, T = batch.T;
  const int64_t N = batch.frames();
  // The frozen reconstruction, as in stage 1 (no grid jitter: the shape does not train), with the
  // VAE's angles in place of the articulation network's.
  const EncoderOutput e = encode(pv, model_.encoder(), batch);
  const Viewpoint vp = predict_viewpoint(e.pose_raw, iter, model_.viewpoint_config());
  const Tensor w2c = vp.w2c.value();
  const BaseMesh base = shape.base.extract(pv, shape.grid_resolution(iter), 0.0);
  PONY_CHECK(base.num_vertices() > 0, "stage 2: the base shape's mesh is empty at iteration ", iter);
  const ArticulationNetwork& art = shape.articulation;
  Tensor teacher;
  VaeOutput out;
  const PosedMeshes m = shape_forward(pv, shape, base, e, vp.w2c, persp, B, T, iter, nullptr, [&](const PosingState& st) {
    {
      NoGradGuard ng;
      teacher = art.forward(pv, e.feat_key, e.tokens, st.rest_bones, w2c, persp).value();
    }
    Var x = vae_bone_inputs(e.feat_key, e.tokens, st.rest_bones, w2c, persp, art.options());
    out = encode_decode(pv, model_.vae(), reshape(x, {B, T, teacher.shape()[1], x.shape()[2]}), *rng);
    return reshape(out.angles, {N, teacher.shape()[1], 3});
  });
  const int64_t J = teacher.shape()[1];
  const RenderOutput r = render(pv, model_.appearance(), m.posed, base, vp.w2c, e.feat_out, model_.config().render, persp);

  LossInputs in;
  in.batch = &batch;
  in.render = &r;
  in.p_selected = vp.selected_probabilities();
  // The pose head, deformation and SDF are frozen: their terms (logit, deform_reg, campose, eikonal)
  // would not reach the VAE, so they are left out.
  in.angles = m.angles;
  in.vae_angles = out.angles;
  in.teacher_angles = teacher.reshaped(Shape{B, T, J, 3});
  in.mu = out.mu;
  in.logvar = out.logvar;
  LossOptions lo;
  lo.arti_reg_on = iter >= model_.config().schedule.arti_reg_iter;
  const LossResult losses = compute_losses(in, model_.config().loss, lo);
  StepResult res;
  res.total = losses.total;
  res.terms = losses.terms;
  return res;
}

StepResult Stage2Model::step(Tape& tape, const FrameBatch& batch, int64_t iter) {
  if (render_losses()) return render_step(tape, batch, iter);
  PONY_CHECK(cache_.iter >= 0, "stage 2: step before the input cache was built (prepare_phase)");
  Rng* rng = context().rng;
  PONY_CHECK(rng != nullptr, "stage 2: the step context has no RNG");
  const int B = batch.B, T = batch.T;
  PONY_CHECK(B >= 1 && T >= 1, "stage 2: batch ", B, " windows of ", T, " frames, expected at least 1 of each");
  if (samples_frames_ != T) {
    samples_ = data::enumerate_samples(index_, T, 1);
    samples_frames_ = T;
  }
  const int64_t J = cache_.bone_inputs.shape()[1], In = cache_.bone_inputs.shape()[2];
  Tensor x(Shape{B, T, J, In}), teacher(Shape{B, T, J, 3});
  for (int b = 0; b < B; ++b) {
    const data::Sample& s = samples_[size_t(rng->next_u64() % samples_.size())];
    const int o = cache_.orientations == 2 && rng->uniform() < 0.5 ? 1 : 0;
    const auto [first, last] = data::sample_window(cache_.length[s.sequence], s.start, T);
    const int pad = T - (last - first);  // padded at the front by repeating the first frame
    for (int t = 0; t < T; ++t) {
      const int64_t row = cache_.row(o, s.sequence, t < pad ? first : first + t - pad);
      copy_rows(cache_.bone_inputs, row, 1, x, int64_t(b) * T + t);
      copy_rows(cache_.teacher, row, 1, teacher, int64_t(b) * T + t);
    }
  }
  const ParamVars pv(tape);
  const Var xv = tape.constant(x.reshaped(Shape{B, T, J, In}));
  const VaeOutput out = encode_decode(pv, model_.vae(), xv, *rng);
  const LossResult losses = vae_stage2_loss(out, teacher, model_.config().loss);
  (void)iter;
  StepResult r;
  r.total = losses.total;
  r.terms = losses.terms;
  return r;
}

}  // namespace pony::train
