#include "rdh/dense/color_octomap.h"

#include <octomap/AbstractOcTree.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace rdh::dense {
namespace {

// First lines of OctoMap's two file formats (AbstractOcTree::fileHeader and
// AbstractOccupancyOcTree::binaryFileHeader).
const std::string kOtHeader = "# Octomap OcTree file";
const std::string kBtHeader = "# Octomap OcTree binary file";
constexpr unsigned kTreeDepth = 16;  // OctoMap's fixed tree depth

std::string quoted(const std::string& path) { return "'" + path + "'"; }

std::string errno_text() { return errno != 0 ? std::string(": ") + std::strerror(errno) : ""; }

void check_resolution(double resolution) {
  if (!std::isfinite(resolution) || resolution <= 0.0) {
    std::ostringstream msg;
    msg << "octomap: resolution must be finite and > 0 metres (got " << resolution << ")";
    throw std::invalid_argument(msg.str());
  }
}

// Pruning that keeps colours: merge eight sibling leaves only if occupancy and colour agree.
// Returns whether `node` is a leaf afterwards.
bool prune_keeping_colors(octomap::ColorOcTree& tree, octomap::ColorOcTreeNode* node) {
  if (!tree.nodeHasChildren(node)) return true;
  bool all_leaves = true;
  for (unsigned i = 0; i < 8; ++i) {
    if (!tree.nodeChildExists(node, i)) {
      all_leaves = false;
    } else if (!prune_keeping_colors(tree, tree.getNodeChild(node, i))) {
      all_leaves = false;
    }
  }
  if (!all_leaves) return false;
  const octomap::ColorOcTreeNode* first = tree.getNodeChild(node, 0);
  for (unsigned i = 1; i < 8; ++i) {
    const octomap::ColorOcTreeNode* child = tree.getNodeChild(node, i);
    if (child->getValue() != first->getValue() || child->getColor() != first->getColor()) {
      return false;
    }
  }
  return tree.pruneNode(node);
}

template <class Tree>
OctreeStats stats_of(const Tree& tree, const std::string& tree_type) {
  OctreeStats s;
  s.tree_type = tree_type;
  s.resolution = tree.getResolution();
  s.nodes = tree.size();
  const unsigned max_depth = tree.getTreeDepth();
  std::array<double, 3> color_sum{0.0, 0.0, 0.0};
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    ++s.leaves;
    const std::uint64_t voxels = std::uint64_t{1} << (3 * (max_depth - it.getDepth()));
    if (!tree.isNodeOccupied(*it)) {
      ++s.free_leaves;
      s.free_voxels += voxels;
      continue;
    }
    ++s.occupied_leaves;
    s.occupied_voxels += voxels;
    // Centre from the key in double precision (getCoordinate() rounds to float).
    const octomap::OcTreeKey key = it.getKey();
    const double half = it.getSize() / 2.0;
    for (unsigned a = 0; a < 3; ++a) {
      const double c = tree.keyToCoord(key[a], it.getDepth());
      s.occupied_min[a] = s.has_occupied ? std::min(s.occupied_min[a], c - half) : c - half;
      s.occupied_max[a] = s.has_occupied ? std::max(s.occupied_max[a], c + half) : c + half;
    }
    s.has_occupied = true;
    if constexpr (std::is_same_v<Tree, octomap::ColorOcTree>) {
      if (it->isColorSet()) {
        const auto color = it->getColor();
        ++s.colored_leaves;
        color_sum[0] += color.r;
        color_sum[1] += color.g;
        color_sum[2] += color.b;
      }
    }
  }
  if (s.colored_leaves > 0) {
    for (std::size_t a = 0; a < 3; ++a) {
      s.mean_color[a] = color_sum[a] / static_cast<double>(s.colored_leaves);
    }
  }
  return s;
}

// Open `path` for writing, let `fill` write into it, and check the stream afterwards.
template <class Fill>
void write_file(const std::string& path, const char* what, Fill&& fill) {
  errno = 0;
  std::ofstream file(path, std::ios_base::out | std::ios_base::binary | std::ios_base::trunc);
  if (!file.is_open()) {
    throw std::runtime_error("cannot open " + quoted(path) + " for writing" + errno_text());
  }
  if (!fill(file)) {
    throw std::runtime_error(std::string("OctoMap failed to write the ") + what + " to " +
                             quoted(path));
  }
  file.flush();
  file.close();
  if (file.fail()) {
    throw std::runtime_error(std::string("error while writing the ") + what + " to " +
                             quoted(path) + errno_text());
  }
}

// ---- reading ------------------------------------------------------------------------------

struct FileHeader {
  bool binary = false;
  std::string id;
  std::uint64_t size = 0;
  double resolution = 0.0;
  std::size_t data_offset = 0;
};

std::string read_whole_file(const std::string& path) {
  errno = 0;
  std::ifstream file(path, std::ios_base::in | std::ios_base::binary);
  if (!file.is_open()) {
    throw std::runtime_error("cannot open " + quoted(path) + " for reading" + errno_text());
  }
  std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  if (file.bad()) {
    throw std::runtime_error("error while reading " + quoted(path) + errno_text());
  }
  return bytes;
}

// The header exactly as OctoMap's AbstractOcTree::readHeader reads it: whitespace-separated
// keywords (`id`, `size`, `res`), `#` comment lines, up to the line `data`.
FileHeader parse_header(const std::string& bytes, const std::string& path) {
  FileHeader h;
  const std::string first_line = bytes.substr(0, bytes.find('\n'));
  if (first_line.compare(0, kBtHeader.size(), kBtHeader) == 0) {
    h.binary = true;
  } else if (first_line.compare(0, kOtHeader.size(), kOtHeader) == 0) {
    h.binary = false;
  } else {
    throw std::runtime_error(quoted(path) + " is not an OctoMap file (its first line is neither '" +
                             kOtHeader + "' nor '" + kBtHeader + "')");
  }
  std::istringstream s(bytes);
  std::string line;
  std::getline(s, line);
  bool data_seen = false;
  bool size_seen = false;
  bool res_seen = false;
  std::string token;
  const auto skip_line = [&s] {
    char c = 0;
    do {
      c = static_cast<char>(s.get());
    } while (s.good() && c != '\n');
  };
  while (!data_seen && (s >> token)) {
    if (token == "data") {
      data_seen = true;
      skip_line();
    } else if (token.compare(0, 1, "#") == 0) {
      skip_line();
    } else if (token == "id") {
      s >> h.id;
    } else if (token == "size") {
      size_seen = static_cast<bool>(s >> h.size);
    } else if (token == "res") {
      res_seen = static_cast<bool>(s >> h.resolution);
    } else {
      skip_line();
    }
  }
  if (!data_seen) {
    throw std::runtime_error(quoted(path) + ": truncated OctoMap header (no 'data' line)");
  }
  if (!size_seen || !res_seen) {
    throw std::runtime_error(quoted(path) + ": OctoMap header lacks 'size' or 'res'");
  }
  if (!std::isfinite(h.resolution) || h.resolution <= 0.0) {
    std::ostringstream msg;
    msg << quoted(path) << ": OctoMap header has an invalid resolution " << h.resolution;
    throw std::runtime_error(msg.str());
  }
  const auto pos = s.tellg();
  h.data_offset = pos < 0 ? bytes.size() : static_cast<std::size_t>(pos);
  return h;
}

[[noreturn]] void throw_corrupt(const std::string& path, const std::string& what) {
  throw std::runtime_error(quoted(path) + ": corrupt OctoMap data (" + what + ")");
}

// Walk the node stream of an `.ot` file: per node `payload` bytes, then one byte with a bit per
// existing child, children depth-first.
void walk_ot_node(const std::string& bytes, std::size_t& pos, unsigned depth, std::size_t payload,
                  const std::string& path) {
  if (bytes.size() - pos < payload + 1) throw_corrupt(path, "truncated");
  pos += payload;
  const auto children = static_cast<unsigned char>(bytes[pos++]);
  if (children != 0 && depth >= kTreeDepth) throw_corrupt(path, "nodes deeper than 16 levels");
  for (unsigned i = 0; i < 8; ++i) {
    if ((children >> i) & 1U) walk_ot_node(bytes, pos, depth + 1, payload, path);
  }
}

// Walk the node stream of a `.bt` file: per node two bytes with two bits per child
// (00 unknown, 01 occupied leaf, 10 free leaf, 11 inner), then the inner children depth-first.
void walk_bt_node(const std::string& bytes, std::size_t& pos, unsigned depth,
                  const std::string& path) {
  if (bytes.size() - pos < 2) throw_corrupt(path, "truncated");
  const auto low = static_cast<unsigned char>(bytes[pos]);
  const auto high = static_cast<unsigned char>(bytes[pos + 1]);
  pos += 2;
  for (unsigned i = 0; i < 8; ++i) {
    const unsigned bits = (i < 4 ? low >> (2 * i) : high >> (2 * (i - 4))) & 3U;
    if (bits == 3U) {
      if (depth + 1 >= kTreeDepth) throw_corrupt(path, "nodes deeper than 16 levels");
      walk_bt_node(bytes, pos, depth + 1, path);
    }
  }
}

OctreeStats read_ot(const std::string& bytes, const FileHeader& h, const std::string& path) {
  if (h.id != "ColorOcTree") {
    throw std::runtime_error(quoted(path) + " holds an octree of type '" + h.id +
                             "', not a ColorOcTree");
  }
  if (h.size > 0) {
    std::size_t pos = h.data_offset;
    walk_ot_node(bytes, pos, 0, sizeof(float) + 3, path);
  }
  std::istringstream stream(bytes);
  std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(stream));
  if (!tree) throw std::runtime_error("OctoMap could not read " + quoted(path));
  const auto* color_tree = dynamic_cast<const octomap::ColorOcTree*>(tree.get());
  if (color_tree == nullptr) {
    throw std::runtime_error(quoted(path) + " holds an octree of type '" + tree->getTreeType() +
                             "', not a ColorOcTree");
  }
  return stats_of(*color_tree, "ColorOcTree");
}

OctreeStats read_bt(const std::string& bytes, const FileHeader& h, const std::string& path) {
  if (h.size > 0) {
    std::size_t pos = h.data_offset;
    walk_bt_node(bytes, pos, 0, path);
  }
  std::istringstream stream(bytes);
  octomap::OcTree tree(h.resolution);
  if (!tree.readBinary(stream)) throw std::runtime_error("OctoMap could not read " + quoted(path));
  return stats_of(tree, "OcTree");
}

}  // namespace

ColorOctomapBuilder::ColorOctomapBuilder(double resolution) {
  check_resolution(resolution);
  tree_ = std::make_unique<octomap::ColorOcTree>(resolution);
}

ColorOctomapBuilder::~ColorOctomapBuilder() = default;

double ColorOctomapBuilder::resolution() const { return tree_->getResolution(); }

void ColorOctomapBuilder::check_batch(const ColorCloud& cloud) const {
  octomap::OcTreeKey key;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    const bool finite = std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
    if (!finite || !tree_->coordToKeyChecked(p.x, p.y, p.z, key)) {
      std::ostringstream msg;
      msg << "octomap: point " << i << " (" << p.x << ", " << p.y << ", " << p.z << ") is "
          << (finite ? "outside the octree's range" : "not finite");
      throw std::invalid_argument(msg.str());
    }
  }
}

void ColorOctomapBuilder::insert_points(const ColorCloud& cloud) {
  check_batch(cloud);
  if (cloud.empty()) return;
  std::vector<octomap::OcTreeKey> keys(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    keys[i] = tree_->coordToKey(p.x, p.y, p.z);
    tree_->updateNode(keys[i], true, /*lazy_eval=*/true);
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    tree_->integrateNodeColor(keys[i], p.r, p.g, p.b);
  }
  dirty_ = true;
}

void ColorOctomapBuilder::insert_scan(const ColorCloud& cloud, const std::array<double, 3>& origin,
                                      double max_range) {
  octomap::OcTreeKey key;
  const bool origin_finite =
      std::isfinite(origin[0]) && std::isfinite(origin[1]) && std::isfinite(origin[2]);
  if (!origin_finite || !tree_->coordToKeyChecked(origin[0], origin[1], origin[2], key)) {
    std::ostringstream msg;
    msg << "octomap: scan origin (" << origin[0] << ", " << origin[1] << ", " << origin[2]
        << ") is " << (origin_finite ? "outside the octree's range" : "not finite");
    throw std::invalid_argument(msg.str());
  }
  if (std::isnan(max_range) || max_range == 0.0 || (max_range > 0.0 && std::isinf(max_range))) {
    std::ostringstream msg;
    msg << "octomap: max range must be finite and > 0, or negative for unlimited (got " << max_range
        << ")";
    throw std::invalid_argument(msg.str());
  }
  check_batch(cloud);
  if (cloud.empty()) return;

  octomap::Pointcloud scan;
  scan.reserve(cloud.size());
  for (const auto& p : cloud) scan.push_back(p.x, p.y, p.z);
  const octomap::point3d sensor(static_cast<float>(origin[0]), static_cast<float>(origin[1]),
                                static_cast<float>(origin[2]));
  tree_->insertPointCloud(scan, sensor, max_range, /*lazy_eval=*/true, /*discretize=*/false);
  for (const auto& p : cloud) {
    const octomap::OcTreeKey k = tree_->coordToKey(p.x, p.y, p.z);
    const octomap::ColorOcTreeNode* node = tree_->search(k);
    if (node != nullptr && tree_->isNodeOccupied(node)) tree_->integrateNodeColor(k, p.r, p.g, p.b);
  }
  dirty_ = true;
}

VoxelState ColorOctomapBuilder::state_at(double x, double y, double z) const {
  octomap::OcTreeKey key;
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z) ||
      !tree_->coordToKeyChecked(x, y, z, key)) {
    return VoxelState::Unknown;
  }
  const octomap::ColorOcTreeNode* node = tree_->search(key);
  if (node == nullptr) return VoxelState::Unknown;
  return tree_->isNodeOccupied(node) ? VoxelState::Occupied : VoxelState::Free;
}

void ColorOctomapBuilder::finish() {
  if (!dirty_) return;
  tree_->updateInnerOccupancy();
  if (tree_->getRoot() != nullptr) prune_keeping_colors(*tree_, tree_->getRoot());
  dirty_ = false;
}

OctreeStats ColorOctomapBuilder::stats() {
  finish();
  return stats_of(*tree_, "ColorOcTree");
}

void ColorOctomapBuilder::write_ot(const std::string& path) {
  finish();
  write_file(path, "ColorOcTree", [this](std::ostream& s) { return tree_->write(s); });
}

void ColorOctomapBuilder::write_bt(const std::string& path) {
  finish();
  // OctoMap's binary stream depends only on each node's occupancy class, so the ColorOcTree's
  // binary data read into an OcTree gives the same maximum-likelihood map.
  octomap::OcTree occupancy(tree_->getResolution());
  if (tree_->getRoot() != nullptr) {
    std::stringstream data;
    tree_->writeBinaryData(data);
    occupancy.readBinaryData(data);
    if (!data) throw std::runtime_error("octomap: converting the ColorOcTree to an OcTree failed");
  }
  // OcTree::writeBinary would do the same, but Debian's liboctomap is built with its debug
  // output on and prints " done." to stderr from it, which --quiet must not show.
  occupancy.toMaxLikelihood();
  occupancy.prune();
  write_file(path, "binary OcTree", [&occupancy](std::ostream& s) {
    s << "# Octomap OcTree binary file\n"
      << "# (feel free to add / change comments, but leave the first line as it is!)\n#\n"
      << "id " << occupancy.getTreeType() << "\nsize " << occupancy.size() << "\nres "
      << occupancy.getResolution() << "\ndata\n";
    occupancy.writeBinaryData(s);
    return static_cast<bool>(s);
  });
}

OctreeStats read_octree_stats(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  const FileHeader header = parse_header(bytes, path);
  return header.binary ? read_bt(bytes, header, path) : read_ot(bytes, header, path);
}

}  // namespace rdh::dense
