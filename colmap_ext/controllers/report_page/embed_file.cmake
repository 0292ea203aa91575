# Writes OUTPUT, a C++ source that defines `std::string_view dpface::FUNCTION()` returning the
# bytes of INPUT exactly (a char array, so no delimiter or escape in the file can break it).
# Run by add_custom_command in colmap_ext/controllers/CMakeLists.txt.
file(READ "${INPUT}" hex HEX)
string(LENGTH "${hex}" num_digits)
math(EXPR num_bytes "${num_digits} / 2")
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
string(REGEX REPLACE "(0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,)"
       "\\1\n" bytes "${bytes}")
get_filename_component(name "${INPUT}" NAME)
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${name} by embed_file.cmake; edit the file, not this.\n"
  "#include <string_view>\n\n"
  "namespace dpface {\n"
  "namespace {\n"
  "constexpr unsigned char kBytes[${num_bytes} + 1] = {\n${bytes}0};\n"
  "}  // namespace\n\n"
  "std::string_view ${FUNCTION}() {\n"
  "  return std::string_view(reinterpret_cast<const char*>(kBytes), ${num_bytes});\n"
  "}\n\n"
  "}  // namespace dpface\n")
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
