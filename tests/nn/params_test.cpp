// params_test.cpp: ParamStore naming, layout, scopes, freezing and binding to a tape.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "autodiff/ops_elementwise.h"
#include "nn/params.h"
#include "error_of.h"

namespace pony {
namespace {

// Runs `f` and returns the pony::Error message it throws ("" if none).
using test::error_of;

TEST(ParamStore, AddLookupAndRegistrationOrder) {
  ParamStore store;
  Param& w = store.add("enc.fc1.weight", Shape{3, 2}, init::constant(real(0.5)));
  Param& b = store.add("enc.fc1.bias", Shape{3});
  store.add("dec.out", Tensor(Shape{2}, {real(1), real(2)}));
  EXPECT_EQ(store.size(), 3u);
  EXPECT_EQ(&store.get("enc.fc1.weight"), &w);
  EXPECT_EQ(store.find("enc.fc1.bias"), &b);
  EXPECT_EQ(store.find("enc.fc1"), nullptr);
  std::vector<std::string> names;
  for (const Param& p : store) names.push_back(p.name());
  EXPECT_EQ(names, (std::vector<std::string>{"enc.fc1.weight", "enc.fc1.bias", "dec.out"}));
  EXPECT_EQ(store.numel(), 6 + 3 + 2);

  store.finalize();
  for (real v : w.values()) EXPECT_EQ(v, real(0.5));
  for (real v : b.values()) EXPECT_EQ(v, real(0));
  EXPECT_EQ(store.get("dec.out").value()[1], real(2));
}

TEST(ParamStore, ErrorsNameTheParameter) {
  ParamStore store;
  store.add("a.b", Shape{2});
  EXPECT_NE(error_of([&] { store.add("a.b", Shape{3}); }).find("duplicate parameter name 'a.b'"), std::string::npos);
  EXPECT_NE(error_of([&] { store.get("a.c"); }).find("no parameter named 'a.c'"), std::string::npos);
  EXPECT_NE(error_of([&] { store.add("", Shape{1}); }).find("empty"), std::string::npos);
  EXPECT_NE(error_of([&] { store.add("a..b", Shape{1}); }).find("empty component"), std::string::npos);
  EXPECT_NE(error_of([&] { store.add("a.", Shape{1}); }).find("empty component"), std::string::npos);
  EXPECT_NE(error_of([&] { store.add("a b", Shape{1}); }).find("'a b'"), std::string::npos);
  EXPECT_NE(error_of([&] { store.add("__metadata__", Shape{1}); }).find("reserved"), std::string::npos);
  // Pointers before finalize() would dangle: refused.
  EXPECT_NE(error_of([&] { store.get("a.b").value(); }).find("not finalized"), std::string::npos);
  Tape tape;
  EXPECT_NE(error_of([&] { store.bind(tape, "a.b"); }).find("not finalized"), std::string::npos);
  store.finalize();
  EXPECT_NE(error_of([&] { store.add("a.c", Shape{1}); }).find("after finalize"), std::string::npos);
}

TEST(ParamStore, OneContiguousAlignedBuffer) {
  ParamStore store;
  Param& a = store.add("a", Shape{5}, init::constant(real(1)));
  Param& b = store.add("b", Shape{2, 3}, init::constant(real(2)));
  Param& c = store.add("c", Shape{}, init::constant(real(3)));  // a scalar
  store.finalize();
  const int64_t align = 64 / static_cast<int64_t>(sizeof(real));
  for (const Param* p : {&a, &b, &c}) {
    EXPECT_EQ(p->offset() % align, 0) << p->name();
    EXPECT_EQ(p->value(), store.values().data() + p->offset());
    EXPECT_EQ(p->grad(), store.grads().data() + p->offset());
    EXPECT_EQ(reinterpret_cast<uintptr_t>(p->value()) % 64, 0u);
  }
  EXPECT_LE(a.offset() + a.numel(), b.offset());
  EXPECT_LE(b.offset() + b.numel(), c.offset());
  EXPECT_GE(static_cast<int64_t>(store.values().size()), c.offset() + 1);
  // Padding is zero, so whole-buffer sums see only the parameters.
  double sum = 0;
  for (real v : store.values()) sum += v;
  EXPECT_EQ(sum, 5 * 1 + 6 * 2 + 3);
  for (real g : store.grads()) EXPECT_EQ(g, real(0));
}

TEST(ParamStore, ScopesPrefixNames) {
  ParamStore store;
  ParamScope art = store.scope("articulation");
  ParamScope block = art.scope("blocks").scope("0");
  Param& qkv = block.add("attn.qkv.weight", Shape{4, 4});
  EXPECT_EQ(qkv.name(), "articulation.blocks.0.attn.qkv.weight");
  EXPECT_EQ(block.full_name("x"), "articulation.blocks.0.x");
  EXPECT_EQ(&block.get("attn.qkv.weight"), &qkv);
  ParamScope root = store.scope("");
  EXPECT_EQ(root.add("top", Shape{1}).name(), "top");
  EXPECT_THROW(store.scope("bad..prefix"), Error);
}

TEST(ParamStore, FreezeByPrefixOnComponentBoundaries) {
  ParamStore store;
  store.add("enc.a", Shape{1});
  store.add("enc.b", Shape{1});
  store.add("encoder.c", Shape{1});  // "enc" must not match "encoder"
  store.add("dec.a", Shape{1});
  store.finalize();
  store.get("enc.a").grads()[0] = real(7);
  EXPECT_EQ(store.freeze("enc"), 2);
  EXPECT_TRUE(store.get("enc.a").frozen());
  EXPECT_TRUE(store.get("enc.b").frozen());
  EXPECT_FALSE(store.get("encoder.c").frozen());
  EXPECT_FALSE(store.get("dec.a").frozen());
  EXPECT_EQ(store.get("enc.a").grads()[0], real(0));  // freezing clears the gradient
  EXPECT_EQ(store.freeze("dec.a"), 1);                 // a full name is a prefix of itself
  EXPECT_EQ(store.unfreeze("enc.b"), 1);
  EXPECT_FALSE(store.get("enc.b").frozen());
  EXPECT_NE(error_of([&] { store.freeze("nothing"); }).find("no parameter under 'nothing'"), std::string::npos);
  EXPECT_EQ(store.under("enc").size(), 2u);
  EXPECT_EQ(store.under("").size(), 4u);
}

TEST(ParamStore, BindAccumulatesIntoTheStoreAndFrozenGetsNoGradient) {
  ParamStore store;
  Param& w = store.add("w", Tensor(Shape{3}, {real(1), real(-2), real(3)}));
  Param& f = store.add("f", Tensor(Shape{3}, {real(4), real(5), real(6)}));
  store.finalize();
  store.freeze("f");
  Tape tape;
  Var vw = store.bind(tape, w);
  Var vf = store.bind(tape, "f");
  EXPECT_TRUE(vw.requires_grad());
  EXPECT_FALSE(vf.requires_grad());
  EXPECT_EQ(vw.data(), w.value());  // read in place
  Var y = mul(mul(vw, vw), vf);    // y_i = w_i^2 f_i
  const real seed[3] = {1, 1, 1};
  tape.backward(y, seed);
  // dy/dw = 2 w f, accumulated in the store's buffer.
  EXPECT_EQ(w.grads()[0], real(2 * 1 * 4));
  EXPECT_EQ(w.grads()[1], real(2 * -2 * 5));
  EXPECT_EQ(w.grads()[2], real(2 * 3 * 6));
  for (real g : f.grads()) EXPECT_EQ(g, real(0));
  // A second pass accumulates; zero_grad clears everything at once.
  tape.clear();
  Var y2 = mul(store.bind(tape, w), real(1));
  tape.backward(y2, seed);
  EXPECT_EQ(w.grads()[0], real(9));
  store.zero_grad();
  for (real g : store.grads()) EXPECT_EQ(g, real(0));
}

TEST(ParamStore, AssignChecksTheShape) {
  ParamStore store;
  Param& p = store.add("p", Shape{2, 2});
  store.finalize();
  p.assign(Tensor(Shape{2, 2}, {real(1), real(2), real(3), real(4)}));
  EXPECT_EQ(p.value_tensor()[3], real(4));
  EXPECT_NE(error_of([&] { p.assign(Tensor(Shape{4})); }).find("'p' has shape [2, 2], got [4]"), std::string::npos);
}

TEST(ParamStore, SeededInitialisersAreReproducible) {
  auto build = [](ParamStore& s, Rng& rng) {
    s.add("a", Shape{8}, init::normal(rng, real(0.1)));
    s.add("b", Shape{8}, init::uniform(rng, real(-1), real(1)));
    s.finalize();
  };
  Rng r1(42), r2(42);
  ParamStore s1, s2;
  build(s1, r1);
  build(s2, r2);
  for (size_t i = 0; i < s1.values().size(); ++i) EXPECT_EQ(s1.values()[i], s2.values()[i]);
  for (real v : s1.get("b").values()) {
    EXPECT_GE(v, real(-1));
    EXPECT_LT(v, real(1));
  }
}

}  // namespace
}  // namespace pony
