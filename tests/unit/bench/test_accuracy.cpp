// swept-bench accuracy's numbers on hand-made inputs whose answers are worked out by hand below.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "accuracy_metrics.hpp"

TEST(Accuracy, HandMadeMotionsGiveTheirMaeAndCounts) {
  swept::bench::AccuracyAccumulator acc(0.005);
  // Motion A (m): errors 2, 6, 2 mm. Points: free/free (TN), predicted 2 mm vs labelled 8 mm (FP),
  // inside/inside (TP). Its minima -1 / -3 mm: TP.
  const std::vector<float> pred_a{0.010f, 0.002f, -0.001f}, label_a{0.012f, 0.008f, -0.003f};
  // Motion B: errors 16, 23 mm. Points: predicted free vs labelled 4 mm (FN), free/free (TN).
  // Minima 7 mm (free) vs 4 mm (collision): FN.
  const std::vector<float> pred_b{0.020f, 0.007f}, label_b{0.004f, 0.030f};
  acc.addMotion(pred_a.data(), label_a.data(), 3);
  acc.addMotion(pred_b.data(), label_b.data(), 2);
  const auto e = acc.errors();
  EXPECT_EQ(e.count, 5);
  EXPECT_NEAR(e.mean, 0.0098, 1e-7);                 // (2 + 6 + 2 + 16 + 23) / 5 mm
  EXPECT_NEAR(e.std, std::sqrt(69.76e-6), 1e-7);     // population std: sum of squared deviations 348.8 mm^2 / 5
  EXPECT_NEAR(e.p99, 0.023, 1e-7);                   // nearest rank ceil(4.95) = 5: the largest
  const auto& p = acc.perPoint();
  EXPECT_EQ(p.total, 5);
  EXPECT_EQ(p.true_pos, 1);
  EXPECT_EQ(p.true_neg, 2);
  EXPECT_EQ(p.false_pos, 1);
  EXPECT_EQ(p.false_neg, 1);
  EXPECT_DOUBLE_EQ(p.accuracy(), 0.6);
  EXPECT_DOUBLE_EQ(p.falsePositiveRate(), 0.2);
  EXPECT_DOUBLE_EQ(p.falseNegativeRate(), 0.2);
  const auto& m = acc.perMotion();
  EXPECT_EQ(m.total, 2);
  EXPECT_EQ(m.true_pos, 1);
  EXPECT_EQ(m.false_neg, 1);
  EXPECT_EQ(m.false_pos + m.true_neg, 0);
}

TEST(Accuracy, DistanceAtTheMarginIsACollision) {
  swept::bench::MarginCounts c;
  c.add(0.005, 0.0051, 0.005);  // predicted exactly at the margin: collision; labelled just above: free
  EXPECT_EQ(c.false_pos, 1);
  EXPECT_EQ(c.labelledFree(), 1);
}

TEST(Accuracy, RejectsBadInput) {
  EXPECT_THROW(swept::bench::AccuracyAccumulator(-0.001), std::invalid_argument);
  swept::bench::AccuracyAccumulator acc(0.005);
  const std::vector<float> pred{0.01f, NAN}, label{0.01f, 0.02f};
  EXPECT_THROW(acc.addMotion(pred.data(), label.data(), 2), std::invalid_argument);
  EXPECT_THROW(acc.addMotion(pred.data(), label.data(), 0), std::invalid_argument);
  EXPECT_EQ(acc.errors().count, 0);  // the rejected motion left nothing behind
  EXPECT_EQ(acc.perPoint().total, 0);
}
