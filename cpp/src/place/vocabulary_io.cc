// DBoW2's text format (see vocabulary.h): parsing with a line number in every error, writing.
#include "rdh/place/vocabulary.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace rdh::place {
namespace {

// Whitespace-separated fields of one line.
std::vector<std::string> fields_of(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  std::string f;
  while (in >> f) out.push_back(f);
  return out;
}

bool parse_long(const std::string& s, long& out) {
  errno = 0;
  char* end = nullptr;
  out = std::strtol(s.c_str(), &end, 10);
  return errno == 0 && end != s.c_str() && *end == '\0';
}

bool parse_double(const std::string& s, double& out) {
  errno = 0;
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return errno == 0 && end != s.c_str() && *end == '\0' && std::isfinite(out);
}

}  // namespace

Vocabulary Vocabulary::load_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("vocabulary " + path + ": cannot open the file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw std::runtime_error("vocabulary " + path + ": read error");
  return parse_text(text.str(), path);
}

Vocabulary Vocabulary::parse_text(const std::string& text, const std::string& name) {
  std::istringstream in(text);
  std::string line;
  long line_no = 0;
  const auto bad = [&](const std::string& m) {
    throw std::runtime_error("vocabulary " + name + ": line " + std::to_string(line_no) + ": " + m);
  };
  Vocabulary v;
  if (!std::getline(in, line)) {
    line_no = 1;
    bad("empty file, expected `k L scoringType weightingType`");
  }
  line_no = 1;
  {
    const auto f = fields_of(line);
    long n[4] = {0, 0, 0, 0};
    if (f.size() != 4 || !parse_long(f[0], n[0]) || !parse_long(f[1], n[1]) ||
        !parse_long(f[2], n[2]) || !parse_long(f[3], n[3])) {
      bad("expected the header `k L scoringType weightingType` (4 integers)");
    }
    // DBoW2's own bounds on the header.
    if (n[0] < 2 || n[0] > 20 || n[1] < 1 || n[1] > 10) {
      bad("branching k must be in [2, 20] and depth L in [1, 10]");
    }
    if (n[2] < 0 || n[2] > 5 || n[3] < 0 || n[3] > 3) bad("unknown scoring or weighting type");
    if (n[2] != 0 || n[3] != 0) {
      bad("only L1 scoring with TF-IDF weighting (types 0 0, ORB-SLAM2's) is supported, got " +
          std::to_string(n[2]) + " " + std::to_string(n[3]));
    }
    v.k_ = static_cast<int>(n[0]);
    v.L_ = static_cast<int>(n[1]);
  }
  v.nodes_.emplace_back();  // the root, which has no line
  const std::size_t expected = 2 + orb::kDescriptorBytes + 1;
  while (std::getline(in, line)) {
    ++line_no;
    const auto f = fields_of(line);
    if (f.empty()) continue;  // DBoW2 files often end with a blank line
    if (f.size() != expected) {
      bad("expected `parentId isLeaf` + 32 descriptor bytes + weight (" + std::to_string(expected) +
          " fields), got " + std::to_string(f.size()) +
          " (truncated or not a DBoW2 ORB vocabulary?)");
    }
    VocabularyNode node;
    long parent = 0;
    long leaf = 0;
    if (!parse_long(f[0], parent) || parent < 0 || parent >= static_cast<long>(v.nodes_.size())) {
      bad("parent id `" + f[0] + "` is not an earlier node");
    }
    if (!parse_long(f[1], leaf) || (leaf != 0 && leaf != 1)) bad("isLeaf must be 0 or 1");
    node.parent = static_cast<NodeId>(parent);
    node.word = leaf == 1 ? 0 : -1;
    for (std::size_t b = 0; b < orb::kDescriptorBytes; ++b) {
      long byte = 0;
      if (!parse_long(f[2 + b], byte) || byte < 0 || byte > 255) {
        bad("descriptor byte " + std::to_string(b) + " `" + f[2 + b] + "` is not in 0..255");
      }
      node.descriptor[b] = static_cast<std::uint8_t>(byte);
    }
    if (!parse_double(f.back(), node.weight) || node.weight < 0) {
      bad("weight `" + f.back() + "` is not a finite number >= 0");
    }
    v.nodes_.push_back(node);
  }
  if (v.nodes_.size() == 1) bad("no nodes after the header (truncated file?)");
  v.finish_tree(name);
  return v;
}

std::string Vocabulary::to_text() const {
  std::string out = std::to_string(k_) + " " + std::to_string(L_) + " " +
                    std::to_string(scoring_type()) + " " + std::to_string(weighting_type()) + "\n";
  char weight[64];
  // Nodes are stored breadth first (training renumbers them so), which is the order DBoW2
  // writes and needs: ids survive a save -> load round trip.
  for (std::size_t id = 1; id < nodes_.size(); ++id) {
    const VocabularyNode& n = nodes_[id];
    out += std::to_string(n.parent);
    out += n.word >= 0 ? " 1" : " 0";
    for (std::uint8_t b : n.descriptor) {
      out += ' ';
      out += std::to_string(b);
    }
    // 17 significant digits: the double reads back bit-identical.
    std::snprintf(weight, sizeof weight, " %.17g\n", n.weight);
    out += weight;
  }
  return out;
}

void Vocabulary::save_text(const std::string& path) const {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("vocabulary: cannot open " + path + " for writing");
  const std::string text = to_text();
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) throw std::runtime_error("vocabulary: writing " + path + " failed");
}

}  // namespace rdh::place
