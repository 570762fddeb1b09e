#include "rdh/orb/quadtree.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <tuple>

namespace rdh::orb {
namespace {

struct Node {
  float x0, y0, x1, y1;
  std::vector<std::size_t> members;

  bool splittable() const { return members.size() > 1 && (x1 - x0) > 1.0F && (y1 - y0) > 1.0F; }
};

// The non-empty quadrants of `node`, in a fixed order (top-left, top-right, bottom-left,
// bottom-right).
std::vector<Node> split(const Node& node, const std::vector<cv::KeyPoint>& kps) {
  const float mx = 0.5F * (node.x0 + node.x1);
  const float my = 0.5F * (node.y0 + node.y1);
  std::array<Node, 4> children = {
      Node{node.x0, node.y0, mx, my, {}}, Node{mx, node.y0, node.x1, my, {}},
      Node{node.x0, my, mx, node.y1, {}}, Node{mx, my, node.x1, node.y1, {}}};
  for (std::size_t i : node.members) {
    const cv::Point2f& p = kps[i].pt;
    const std::size_t q = (p.x < mx ? 0U : 1U) + (p.y < my ? 0U : 2U);
    children[q].members.push_back(i);
  }
  std::vector<Node> out;
  for (auto& c : children) {
    if (!c.members.empty()) out.push_back(std::move(c));
  }
  return out;
}

// Strongest first; ties by row, then column (so the order never depends on the input order).
bool stronger(const cv::KeyPoint& a, const cv::KeyPoint& b) {
  return std::make_tuple(-a.response, a.pt.y, a.pt.x) <
         std::make_tuple(-b.response, b.pt.y, b.pt.x);
}

}  // namespace

std::vector<cv::KeyPoint> distribute_quadtree(const std::vector<cv::KeyPoint>& candidates,
                                              const cv::Rect2f& region, std::size_t budget) {
  if (candidates.empty() || budget == 0) return {};
  if (candidates.size() <= budget) {
    std::vector<cv::KeyPoint> all = candidates;
    std::sort(all.begin(), all.end(), stronger);
    return all;
  }
  // Roughly square root nodes side by side along the longer axis.
  const float w = std::max(region.width, 1.0F);
  const float h = std::max(region.height, 1.0F);
  const bool wide = w >= h;
  const int n_root = std::max(1, static_cast<int>(std::lround(wide ? w / h : h / w)));
  std::vector<Node> roots;
  for (int i = 0; i < n_root; ++i) {
    const float a = static_cast<float>(i) / static_cast<float>(n_root);
    const float b = static_cast<float>(i + 1) / static_cast<float>(n_root);
    if (wide) {
      roots.push_back({region.x + a * w, region.y, region.x + b * w, region.y + h, {}});
    } else {
      roots.push_back({region.x, region.y + a * h, region.x + w, region.y + b * h, {}});
    }
  }
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const cv::Point2f& p = candidates[i].pt;
    const float rel = wide ? (p.x - region.x) / w : (p.y - region.y) / h;
    const int k =
        std::clamp(static_cast<int>(std::floor(rel * static_cast<float>(n_root))), 0, n_root - 1);
    roots[static_cast<std::size_t>(k)].members.push_back(i);
  }
  std::vector<Node> nodes;
  for (auto& r : roots) {
    if (!r.members.empty()) nodes.push_back(std::move(r));
  }

  while (nodes.size() < budget) {
    std::vector<std::size_t> splittable;
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      if (nodes[i].splittable()) splittable.push_back(i);
    }
    if (splittable.empty()) break;
    if (nodes.size() + 3 * splittable.size() < budget) {
      // A whole breadth-first round stays under the budget: split every node.
      std::vector<Node> next;
      next.reserve(4 * nodes.size());
      for (auto& n : nodes) {
        if (n.splittable()) {
          for (auto& c : split(n, candidates)) next.push_back(std::move(c));
        } else {
          next.push_back(std::move(n));
        }
      }
      nodes = std::move(next);
      continue;
    }
    // Last round: split the most populated nodes first until the budget is reached.
    std::stable_sort(splittable.begin(), splittable.end(), [&](std::size_t a, std::size_t b) {
      return nodes[a].members.size() > nodes[b].members.size();
    });
    std::vector<bool> replaced(nodes.size(), false);
    std::vector<Node> added;
    std::size_t count = nodes.size();
    for (std::size_t i : splittable) {
      if (count >= budget) break;
      std::vector<Node> children = split(nodes[i], candidates);
      count += children.size() - 1;
      replaced[i] = true;
      for (auto& c : children) added.push_back(std::move(c));
    }
    std::vector<Node> next;
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      if (!replaced[i]) next.push_back(std::move(nodes[i]));
    }
    for (auto& c : added) next.push_back(std::move(c));
    nodes = std::move(next);
    break;
  }

  std::vector<cv::KeyPoint> picked;
  picked.reserve(nodes.size());
  for (const auto& n : nodes) {
    std::size_t best = n.members.front();
    for (std::size_t i : n.members) {
      if (stronger(candidates[i], candidates[best])) best = i;
    }
    picked.push_back(candidates[best]);
  }
  std::sort(picked.begin(), picked.end(), stronger);
  if (picked.size() > budget) picked.resize(budget);
  return picked;
}

}  // namespace rdh::orb
