#include "util/option_manager.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <type_traits>

#include "util/error.h"

namespace dpface {
namespace {

std::string ToLower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

std::string FormatDouble(double value) {
  std::ostringstream stream;
  stream << value;
  return stream.str();
}

}  // namespace

OptionManager::OptionManager(std::string command, std::string summary)
    : command_(std::move(command)), summary_(std::move(summary)) {}

void OptionManager::AddOption(Option option) {
  for (const Option& existing : options_) {
    DPFACE_CHECK(existing.name != option.name, "option registered twice: ", option.name);
  }
  options_.push_back(std::move(option));
}

void OptionManager::Add(const std::string& name, bool* value, const std::string& help,
                        bool required) {
  Option option;
  option.name = name;
  option.help = help;
  option.type = "bool";
  option.required = required;
  option.default_text = *value ? "1" : "0";
  option.parse = [name, value](const std::string& text) {
    const std::string lower = ToLower(text);
    if (lower == "1" || lower == "true") {
      *value = true;
    } else if (lower == "0" || lower == "false") {
      *value = false;
    } else {
      throw UsageError(StrCat("--", name, ": expected 0 or 1, got '", text, "'"));
    }
  };
  option.value = [value]() { return nlohmann::json(*value); };
  AddOption(std::move(option));
}

void OptionManager::Add(const std::string& name, int* value, const std::string& help,
                        bool required) {
  Option option;
  option.name = name;
  option.help = help;
  option.type = "int";
  option.required = required;
  option.default_text = std::to_string(*value);
  option.parse = [name, value](const std::string& text) {
    char* end = nullptr;
    errno = 0;
    const long parsed = std::strtol(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || errno != 0 || parsed < INT32_MIN || parsed > INT32_MAX) {
      throw UsageError(StrCat("--", name, ": expected an integer, got '", text, "'"));
    }
    *value = static_cast<int>(parsed);
  };
  option.value = [value]() { return nlohmann::json(*value); };
  AddOption(std::move(option));
}

template <typename Real>
void OptionManager::AddReal(const std::string& name, Real* value, const std::string& help,
                            bool required) {
  Option option;
  option.name = name;
  option.help = help;
  option.type = "float";
  option.required = required;
  option.default_text = FormatDouble(*value);
  option.parse = [name, value](const std::string& text) {
    char* end = nullptr;
    errno = 0;
    const Real parsed = std::is_same<Real, float>::value ? std::strtof(text.c_str(), &end)
                                                         : std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || errno != 0 || !std::isfinite(parsed)) {
      throw UsageError(StrCat("--", name, ": expected a number, got '", text, "'"));
    }
    *value = parsed;
  };
  option.value = [value]() { return nlohmann::json(*value); };
  AddOption(std::move(option));
}

void OptionManager::Add(const std::string& name, double* value, const std::string& help,
                        bool required) {
  AddReal(name, value, help, required);
}

void OptionManager::Add(const std::string& name, float* value, const std::string& help,
                        bool required) {
  AddReal(name, value, help, required);
}

void OptionManager::Add(const std::string& name, std::string* value, const std::string& help,
                        bool required) {
  Option option;
  option.name = name;
  option.help = help;
  option.type = "text";
  option.required = required;
  option.default_text = *value;
  option.parse = [value](const std::string& text) { *value = text; };
  option.value = [value]() { return nlohmann::json(*value); };
  AddOption(std::move(option));
}

void OptionManager::AddChoice(const std::string& name, std::string* value,
                              const std::vector<std::string>& choices, const std::string& help) {
  Option option;
  option.name = name;
  std::string joined;
  for (const std::string& choice : choices) joined += (joined.empty() ? "" : "|") + choice;
  option.help = help;
  option.type = joined;
  option.default_text = *value;
  option.parse = [name, value, choices, joined](const std::string& text) {
    if (std::find(choices.begin(), choices.end(), text) == choices.end()) {
      throw UsageError(StrCat("--", name, ": expected one of ", joined, ", got '", text, "'"));
    }
    *value = text;
  };
  option.value = [value]() { return nlohmann::json(*value); };
  AddOption(std::move(option));
}

bool OptionManager::ParseOrPrintHelp(int argc, char** argv, int first) {
  Parse(argc, argv, first);
  if (help_requested_) std::cout << Help();
  return !help_requested_;
}

void OptionManager::Parse(int argc, char** argv, int first) {
  for (int i = first; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "-h" || arg == "--help" || arg == "help") {
      help_requested_ = true;
      continue;
    }
    if (arg.rfind("--", 0) != 0) {
      throw UsageError(StrCat("unexpected argument '", arg, "' (options look like --name value; ",
                              "see 'dpface ", command_, " -h')"));
    }
    std::string name = arg.substr(2);
    std::string text;
    bool has_value = false;
    const size_t equals = name.find('=');
    if (equals != std::string::npos) {
      text = name.substr(equals + 1);
      name = name.substr(0, equals);
      has_value = true;
    }
    const Option& option = options_[IndexOf(name)];
    if (!has_value) {
      if (i + 1 >= argc) {
        throw UsageError(StrCat("--", name, ": missing value (expected ", option.type, ")"));
      }
      text = argv[++i];
    }
    Set(name, text);
  }
  if (help_requested_) return;
  for (const Option& option : options_) {
    if (option.required && !option.set) {
      throw UsageError(StrCat("missing required option --", option.name, " (", option.help, ")"));
    }
  }
}

size_t OptionManager::IndexOf(const std::string& name) const {
  const auto it = std::find_if(options_.begin(), options_.end(),
                               [&name](const Option& option) { return option.name == name; });
  if (it == options_.end()) {
    throw UsageError(StrCat("unknown option --", name, " for 'dpface ", command_, "' (see 'dpface ",
                            command_, " -h')"));
  }
  return static_cast<size_t>(it - options_.begin());
}

std::vector<std::string> OptionManager::Names() const {
  std::vector<std::string> names;
  for (const Option& option : options_) names.push_back(option.name);
  return names;
}

std::string OptionManager::Type(const std::string& name) const {
  return options_[IndexOf(name)].type;
}

void OptionManager::Set(const std::string& name, const std::string& text) {
  Option& option = options_[IndexOf(name)];
  option.parse(text);
  option.set = true;
}

void OptionManager::Check(const std::function<void()>& check,
                          const std::vector<std::string>& groups) const {
  try {
    check();
  } catch (const UsageError& error) {
    const std::string message = error.what();
    const auto is_identifier = [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
    };
    // The registered option whose field name is the longest identifier the message contains.
    const Option* named = nullptr;
    size_t named_length = 0;
    if (message.find("--") != std::string::npos) throw;  // already names a flag
    for (const Option& option : options_) {
      const size_t dot = option.name.rfind('.');
      const std::string group = dot == std::string::npos ? "" : option.name.substr(0, dot);
      if (!groups.empty() && std::find(groups.begin(), groups.end(), group) == groups.end()) {
        continue;
      }
      const std::string field = option.name.substr(option.name.rfind('.') + 1);
      for (size_t at = message.find(field); at != std::string::npos;
           at = message.find(field, at + 1)) {
        const size_t end = at + field.size();
        const bool whole = (at == 0 || !is_identifier(message[at - 1])) &&
                           (end == message.size() || !is_identifier(message[end]));
        if (whole && field.size() > named_length) {
          named = &option;
          named_length = field.size();
        }
      }
    }
    if (named == nullptr) throw;
    throw UsageError(StrCat("--", named->name, ": ", message));
  }
}

bool OptionManager::IsSet(const std::string& name) const {
  for (const Option& option : options_) {
    if (option.name == name) return option.set;
  }
  return false;
}

std::string OptionManager::Help() const {
  std::ostringstream out;
  out << "Usage: dpface " << command_ << " [options]\n";
  if (!summary_.empty()) out << "\n" << summary_ << "\n";
  out << "\nOptions:\n";
  for (const Option& option : options_) {
    out << "  --" << option.name << " <" << option.type << ">";
    if (option.required) {
      out << " (required)";
    } else {
      out << " (default: " << (option.default_text.empty() ? "\"\"" : option.default_text) << ")";
    }
    out << "\n      " << option.help << "\n";
  }
  return out.str();
}

nlohmann::json OptionManager::ToJson() const {
  nlohmann::json json = nlohmann::json::object();
  for (const Option& option : options_) json[option.name] = option.value();
  return json;
}

void OptionManager::Log() const {
  for (const Option& option : options_) {
    LOG(INFO) << "  " << option.name << " = " << option.value().dump();
  }
}

}  // namespace dpface
