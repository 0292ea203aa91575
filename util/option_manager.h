#pragma once

// Command-line options in COLMAP's style: `--Group.option value` (or `--Group.option=value`).
//
// A command registers each option with a pointer to the field it sets, its help text and whether
// it is required; the default is the field's current value. Parse() throws UsageError naming the
// flag and what was expected. Booleans take 1/0/true/false. `-h`/`--help` sets help_requested().

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace dpface {

class OptionManager {
 public:
  explicit OptionManager(std::string command, std::string summary = "");

  void Add(const std::string& name, bool* value, const std::string& help, bool required = false);
  void Add(const std::string& name, int* value, const std::string& help, bool required = false);
  void Add(const std::string& name, double* value, const std::string& help,
           bool required = false);
  void Add(const std::string& name, float* value, const std::string& help,
           bool required = false);
  void Add(const std::string& name, std::string* value, const std::string& help,
           bool required = false);
  // A string option restricted to `choices`.
  void AddChoice(const std::string& name, std::string* value,
                 const std::vector<std::string>& choices, const std::string& help);

  // Parses argv[first..argc). Throws UsageError on an unknown flag, a missing value, a value that
  // does not parse, or a missing required option (unless help was requested).
  void Parse(int argc, char** argv, int first = 2);

  // A command's usual start: Parse, and on -h/--help print Help() to stdout and return false
  // (the command then exits 0); true when the command should run.
  bool ParseOrPrintHelp(int argc, char** argv, int first = 2);

  bool help_requested() const { return help_requested_; }
  // Whether the user gave this option on the command line.
  bool IsSet(const std::string& name) const;

  // The registered options' names, in registration order.
  std::vector<std::string> Names() const;
  // An option's type as Help() shows it: bool, int, float, text, or its choices joined by '|'.
  // Throws UsageError for an unknown name.
  std::string Type(const std::string& name) const;
  // Sets an option from its command-line text, as Parse does (UsageError when it does not parse).
  void Set(const std::string& name, const std::string& text);

  // Runs `check` (an options struct's Check()); a UsageError it throws is rethrown as one line that
  // starts with the flag as the user types it ("--ModelFit.trim_fraction: ...") when the message
  // names the field of a registered option of `groups` (all options when empty) and not a flag.
  void Check(const std::function<void()>& check, const std::vector<std::string>& groups = {}) const;

  // Usage text: every option with its default and meaning.
  std::string Help() const;
  // The resolved option values, for logs and reports.
  nlohmann::json ToJson() const;
  // Logs every option's value.
  void Log() const;

 private:
  struct Option {
    std::string name;
    std::string help;
    std::string default_text;
    std::string type;
    bool required = false;
    bool set = false;
    std::function<void(const std::string&)> parse;
    std::function<nlohmann::json()> value;
  };
  void AddOption(Option option);
  template <typename Real>
  void AddReal(const std::string& name, Real* value, const std::string& help, bool required);
  size_t IndexOf(const std::string& name) const;  // UsageError for an unknown name

  std::string command_;
  std::string summary_;
  std::vector<Option> options_;
  bool help_requested_ = false;
};

}  // namespace dpface
