#include "stlgame/io/yaml_config.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "stlgame/error.h"
#include "stlgame/io/utf8.h"

namespace stlgame::io {

YamlMap::YamlMap(const YAML::Node& node, std::string path) : node_(node), path_(std::move(path)) {
  if (node_ && !node_.IsNull() && !node_.IsMap()) {
    throw UserError((path_.empty() ? std::string("the document") : path_) + " must be a mapping");
  }
}

std::string YamlMap::key_path(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

bool YamlMap::has(const std::string& key) const {
  return node_ && node_.IsMap() && node_[key] && !node_[key].IsNull();
}

YAML::Node YamlMap::required(const std::string& key) {
  known_.insert(key);
  if (!has(key)) throw UserError("missing required key '" + key_path(key) + "'");
  return node_[key];
}

YAML::Node YamlMap::node(const std::string& key) {
  known_.insert(key);
  return has(key) ? node_[key] : YAML::Node();
}

namespace {
double as_number(const YAML::Node& n, const std::string& where) {
  double v = 0;
  try {
    if (!n.IsScalar()) throw YAML::Exception(YAML::Mark(), "");
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    throw UserError("'" + where + "' must be a number");
  }
  if (!std::isfinite(v)) throw UserError("'" + where + "' must be finite");
  return v;
}
}  // namespace

double YamlMap::number(const std::string& key) { return as_number(required(key), key_path(key)); }

double YamlMap::number(const std::string& key, double fallback) {
  known_.insert(key);
  return has(key) ? as_number(node_[key], key_path(key)) : fallback;
}

int64_t YamlMap::integer(const std::string& key) {
  const YAML::Node n = required(key);
  try {
    if (!n.IsScalar()) throw YAML::Exception(YAML::Mark(), "");
    return n.as<int64_t>();
  } catch (const YAML::Exception&) {
    throw UserError("'" + key_path(key) + "' must be an integer");
  }
}

int64_t YamlMap::integer(const std::string& key, int64_t fallback) {
  known_.insert(key);
  return has(key) ? integer(key) : fallback;
}

std::string YamlMap::string(const std::string& key) {
  const YAML::Node n = required(key);
  if (!n.IsScalar()) throw UserError("'" + key_path(key) + "' must be a string");
  std::string value = n.as<std::string>();
  if (!io::valid_utf8(value)) throw UserError("'" + key_path(key) + "' is not valid UTF-8 text");
  // Control characters (a carriage return, from "\r" or a bare CR in the file) are not
  // kept by a write and read of the file either (found by fuzz_config), and no setting
  // needs them; line breaks and tabs (a block-scalar spec) are kept.
  for (const char c : value) {
    const auto u = static_cast<unsigned char>(c);
    if ((u < 0x20 && u != '\t' && u != '\n') || u == 0x7f) {
      throw UserError("'" + key_path(key) + "' holds a control character");
    }
  }
  return value;
}

std::string YamlMap::string(const std::string& key, const std::string& fallback) {
  known_.insert(key);
  return has(key) ? string(key) : fallback;
}

bool YamlMap::boolean(const std::string& key, bool fallback) {
  known_.insert(key);
  if (!has(key)) return fallback;
  try {
    return node_[key].as<bool>();
  } catch (const YAML::Exception&) {
    throw UserError("'" + key_path(key) + "' must be true or false");
  }
}

std::vector<double> YamlMap::numbers(const std::string& key) {
  const YAML::Node n = required(key);
  if (!n.IsSequence()) throw UserError("'" + key_path(key) + "' must be a list of numbers");
  std::vector<double> out;
  for (size_t i = 0; i < n.size(); ++i) {
    out.push_back(as_number(n[i], key_path(key) + "[" + std::to_string(i) + "]"));
  }
  return out;
}

std::string scalar_key(const YAML::Node& key, const std::string& mapping_path) {
  if (key.IsNull()) return "null";  // "~: 1" or ": 1", as yaml-cpp spells it
  if (!key.IsScalar()) {
    throw UserError(
        (mapping_path.empty() ? std::string("the document") : "'" + mapping_path + "'") +
        " has a key that is not a plain name (a list or mapping used as a key)");
  }
  return key.Scalar();
}

void YamlMap::finish() const {
  if (!node_ || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string key = scalar_key(kv.first, path_);
    if (known_.count(key)) continue;
    std::string list;
    for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
    throw UserError("unknown key '" + key_path(key) + "' (known keys: " + list + ")");
  }
}

YAML::Node parse_yaml(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw UserError(source + ":" + std::to_string(e.mark.line + 1) + ":" +
                    std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
  }
}

void rethrow_naming_source(const std::string& source) {
  try {
    throw;
  } catch (const UserError& e) {
    const std::string message = e.what();
    if (message.rfind(source, 0) == 0) throw;
    throw UserError(source + ": " + message);
  }
}

}  // namespace stlgame::io
