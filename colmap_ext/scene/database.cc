#include "colmap_ext/scene/database.h"

#include <sqlite3.h>

#include <cstring>
#include <map>
#include <memory>
#include <set>

#include "util/error.h"

namespace dpface::colmap {
namespace {

// COLMAP 3.8's schema, as `colmap database_creator` writes it (src/base/database.cc).
constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS cameras (
  camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  model INTEGER NOT NULL,
  width INTEGER NOT NULL,
  height INTEGER NOT NULL,
  params BLOB,
  prior_focal_length INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS images (
  image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  name TEXT NOT NULL UNIQUE,
  camera_id INTEGER NOT NULL,
  prior_qw REAL, prior_qx REAL, prior_qy REAL, prior_qz REAL,
  prior_tx REAL, prior_ty REAL, prior_tz REAL,
  CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),
  FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS keypoints (
  image_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL,
  cols INTEGER NOT NULL,
  data BLOB,
  FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors (
  image_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL,
  cols INTEGER NOT NULL,
  data BLOB,
  FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches (
  pair_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL,
  cols INTEGER NOT NULL,
  data BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries (
  pair_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL,
  cols INTEGER NOT NULL,
  data BLOB,
  config INTEGER NOT NULL,
  F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB);
)sql";

struct SqliteCloser {
  void operator()(sqlite3* database) const { sqlite3_close(database); }
};
struct StatementFinalizer {
  void operator()(sqlite3_stmt* statement) const { sqlite3_finalize(statement); }
};
using SqlitePtr = std::unique_ptr<sqlite3, SqliteCloser>;
using StatementPtr = std::unique_ptr<sqlite3_stmt, StatementFinalizer>;

SqlitePtr Open(const fs::path& path, int flags) {
  sqlite3* database = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &database, flags, nullptr);
  SqlitePtr owned(database);
  if (rc != SQLITE_OK) {
    throw InputError(StrCat("cannot open the COLMAP database ", path.string(), ": ",
                            database ? sqlite3_errmsg(database) : "out of memory"));
  }
  return owned;
}

void Check(sqlite3* database, int rc, const fs::path& path, const char* what) {
  if (rc != SQLITE_OK && rc != SQLITE_DONE && rc != SQLITE_ROW) {
    throw InputError(
        StrCat("COLMAP database ", path.string(), ": ", what, ": ", sqlite3_errmsg(database)));
  }
}

StatementPtr Prepare(sqlite3* database, const char* sql, const fs::path& path) {
  sqlite3_stmt* statement = nullptr;
  Check(database, sqlite3_prepare_v2(database, sql, -1, &statement, nullptr), path, sql);
  return StatementPtr(statement);
}

template <typename T>
void BindBlob(sqlite3_stmt* statement, int column, const std::vector<T>& values) {
  sqlite3_bind_blob(statement, column, values.data(), static_cast<int>(values.size() * sizeof(T)),
                    SQLITE_TRANSIENT);
}

template <typename T>
std::vector<T> ColumnBlob(sqlite3_stmt* statement, int column) {
  const int bytes = sqlite3_column_bytes(statement, column);
  std::vector<T> values(static_cast<size_t>(bytes) / sizeof(T));
  if (bytes > 0) std::memcpy(values.data(), sqlite3_column_blob(statement, column), bytes);
  return values;
}

// Rows of (idx1, idx2) as COLMAP's uint32 N x 2 blob, swapped when the pair is stored reversed.
std::vector<uint32_t> MatchesBlob(const std::vector<std::pair<uint32_t, uint32_t>>& matches,
                                  bool swap) {
  std::vector<uint32_t> blob;
  blob.reserve(2 * matches.size());
  for (const auto& [a, b] : matches) {
    blob.push_back(swap ? b : a);
    blob.push_back(swap ? a : b);
  }
  return blob;
}

std::vector<std::pair<uint32_t, uint32_t>> MatchesFromBlob(const std::vector<uint32_t>& blob) {
  std::vector<std::pair<uint32_t, uint32_t>> matches;
  for (size_t i = 0; i + 1 < blob.size(); i += 2) matches.emplace_back(blob[i], blob[i + 1]);
  return matches;
}

void InsertMatches(sqlite3* database, const char* sql, uint64_t pair_id,
                   const std::vector<uint32_t>& blob, int config, const fs::path& path) {
  const StatementPtr statement = Prepare(database, sql, path);
  sqlite3_bind_int64(statement.get(), 1, static_cast<sqlite3_int64>(pair_id));
  sqlite3_bind_int64(statement.get(), 2, static_cast<sqlite3_int64>(blob.size() / 2));
  sqlite3_bind_int64(statement.get(), 3, blob.empty() ? 0 : 2);
  BindBlob(statement.get(), 4, blob);
  if (config >= 0) sqlite3_bind_int(statement.get(), 5, config);
  Check(database, sqlite3_step(statement.get()), path, sql);
}

}  // namespace

uint64_t ImagePairToPairId(uint32_t image_id1, uint32_t image_id2) {
  if (image_id1 > image_id2) std::swap(image_id1, image_id2);
  return kMaxNumImages * image_id1 + image_id2;
}

std::pair<uint32_t, uint32_t> PairIdToImagePair(uint64_t pair_id) {
  return {static_cast<uint32_t>(pair_id / kMaxNumImages),
          static_cast<uint32_t>(pair_id % kMaxNumImages)};
}

void Database::Validate() const {
  std::set<uint32_t> camera_ids;
  for (const Camera& camera : cameras) {
    if (camera.camera_id == 0 || !camera_ids.insert(camera.camera_id).second) {
      throw Error(StrCat("database: camera id ", camera.camera_id, " is zero or given twice"));
    }
    if (static_cast<int>(camera.params.size()) != CameraModelNumParams(camera.model)) {
      throw Error(StrCat("database: camera ", camera.camera_id, " has ", camera.params.size(),
                         " params, its model ", CameraModelName(camera.model), " takes ",
                         CameraModelNumParams(camera.model)));
    }
  }
  std::map<uint32_t, size_t> num_keypoints;
  std::set<std::string> names;
  for (const DatabaseImage& image : images) {
    if (image.image_id == 0 || image.image_id >= kMaxNumImages ||
        !num_keypoints.emplace(image.image_id, image.keypoints_px.size()).second) {
      throw Error(StrCat("database: image id ", image.image_id, " is out of range or given twice"));
    }
    if (!names.insert(image.name).second) {
      throw Error(StrCat("database: image name '", image.name, "' is given twice"));
    }
    if (camera_ids.count(image.camera_id) == 0) {
      throw Error(StrCat("database: image ", image.name, " names camera ", image.camera_id,
                         ", which does not exist"));
    }
  }
  std::set<uint64_t> pair_ids;
  for (const DatabaseMatches& pair : pairs) {
    const auto a = num_keypoints.find(pair.image_id1), b = num_keypoints.find(pair.image_id2);
    if (a == num_keypoints.end() || b == num_keypoints.end() || pair.image_id1 == pair.image_id2) {
      throw Error(StrCat("database: pair (", pair.image_id1, ", ", pair.image_id2,
                         ") names a missing image or one image twice"));
    }
    if (!pair_ids.insert(ImagePairToPairId(pair.image_id1, pair.image_id2)).second) {
      throw Error(
          StrCat("database: pair (", pair.image_id1, ", ", pair.image_id2, ") is given twice"));
    }
    for (const auto* list : {&pair.matches, &pair.inlier_matches}) {
      for (const auto& [index1, index2] : *list) {
        if (index1 >= a->second || index2 >= b->second) {
          throw Error(StrCat("database: pair (", pair.image_id1, ", ", pair.image_id2,
                             ") matches keypoint ", index1, " / ", index2, " of ", a->second, " / ",
                             b->second));
        }
      }
    }
  }
}

void WriteDatabase(const Database& database, const fs::path& path) {
  database.Validate();
  AtomicWriteWith(path, [&](const fs::path& temporary) {
    std::error_code error;
    fs::remove(temporary, error);
    const SqlitePtr db = Open(temporary, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    sqlite3* handle = db.get();
    Check(handle, sqlite3_exec(handle, kSchema, nullptr, nullptr, nullptr), temporary, "schema");
    Check(handle, sqlite3_exec(handle, "BEGIN TRANSACTION", nullptr, nullptr, nullptr), temporary,
          "begin");
    for (const Camera& camera : database.cameras) {
      const StatementPtr statement =
          Prepare(handle, "INSERT INTO cameras VALUES (?, ?, ?, ?, ?, ?)", temporary);
      sqlite3_bind_int64(statement.get(), 1, camera.camera_id);
      sqlite3_bind_int(statement.get(), 2, static_cast<int>(camera.model));
      sqlite3_bind_int64(statement.get(), 3, static_cast<sqlite3_int64>(camera.width));
      sqlite3_bind_int64(statement.get(), 4, static_cast<sqlite3_int64>(camera.height));
      BindBlob(statement.get(), 5, camera.params);
      sqlite3_bind_int(statement.get(), 6, 1);
      Check(handle, sqlite3_step(statement.get()), temporary, "cameras");
    }
    for (const DatabaseImage& image : database.images) {
      const StatementPtr statement =
          Prepare(handle, "INSERT INTO images VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", temporary);
      sqlite3_bind_int64(statement.get(), 1, image.image_id);
      sqlite3_bind_text(statement.get(), 2, image.name.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_int64(statement.get(), 3, image.camera_id);
      if (image.cam_from_world_prior) {
        const Eigen::Quaterniond& q = image.cam_from_world_prior->rotation;
        const Eigen::Vector3d& t = image.cam_from_world_prior->translation;
        const double values[7] = {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()};
        for (int i = 0; i < 7; ++i) sqlite3_bind_double(statement.get(), 4 + i, values[i]);
      }
      Check(handle, sqlite3_step(statement.get()), temporary, "images");
      std::vector<float> keypoints;
      keypoints.reserve(2 * image.keypoints_px.size());
      for (const Eigen::Vector2f& p : image.keypoints_px) {
        keypoints.push_back(p.x());
        keypoints.push_back(p.y());
      }
      const StatementPtr insert =
          Prepare(handle, "INSERT INTO keypoints VALUES (?, ?, ?, ?)", temporary);
      sqlite3_bind_int64(insert.get(), 1, image.image_id);
      sqlite3_bind_int64(insert.get(), 2, static_cast<sqlite3_int64>(image.keypoints_px.size()));
      sqlite3_bind_int64(insert.get(), 3, 2);
      BindBlob(insert.get(), 4, keypoints);
      Check(handle, sqlite3_step(insert.get()), temporary, "keypoints");
    }
    for (const DatabaseMatches& pair : database.pairs) {
      const uint64_t pair_id = ImagePairToPairId(pair.image_id1, pair.image_id2);
      const bool swap = pair.image_id1 > pair.image_id2;
      InsertMatches(handle, "INSERT INTO matches VALUES (?, ?, ?, ?)", pair_id,
                    MatchesBlob(pair.matches, swap), -1, temporary);
      InsertMatches(handle,
                    "INSERT INTO two_view_geometries (pair_id, rows, cols, data, config) VALUES "
                    "(?, ?, ?, ?, ?)",
                    pair_id, MatchesBlob(pair.inlier_matches, swap), static_cast<int>(pair.config),
                    temporary);
    }
    Check(handle, sqlite3_exec(handle, "COMMIT", nullptr, nullptr, nullptr), temporary, "commit");
  });
}

Database ReadDatabase(const fs::path& path) {
  if (!fs::is_regular_file(path)) {
    throw InputError(StrCat("COLMAP database ", path.string(), " does not exist"));
  }
  const SqlitePtr db = Open(path, SQLITE_OPEN_READONLY);
  sqlite3* handle = db.get();
  Database database;
  {
    const StatementPtr statement =
        Prepare(handle, "SELECT camera_id, model, width, height, params FROM cameras", path);
    while (sqlite3_step(statement.get()) == SQLITE_ROW) {
      Camera camera;
      camera.camera_id = static_cast<uint32_t>(sqlite3_column_int64(statement.get(), 0));
      camera.model = CameraModelFromId(sqlite3_column_int(statement.get(), 1));
      camera.width = static_cast<uint64_t>(sqlite3_column_int64(statement.get(), 2));
      camera.height = static_cast<uint64_t>(sqlite3_column_int64(statement.get(), 3));
      camera.params = ColumnBlob<double>(statement.get(), 4);
      database.cameras.push_back(camera);
    }
  }
  std::map<uint32_t, size_t> index_of_image;
  {
    const StatementPtr statement = Prepare(
        handle,
        "SELECT image_id, name, camera_id, prior_qw, prior_qx, prior_qy, prior_qz, prior_tx, "
        "prior_ty, prior_tz FROM images ORDER BY image_id",
        path);
    while (sqlite3_step(statement.get()) == SQLITE_ROW) {
      DatabaseImage image;
      image.image_id = static_cast<uint32_t>(sqlite3_column_int64(statement.get(), 0));
      image.name = reinterpret_cast<const char*>(sqlite3_column_text(statement.get(), 1));
      image.camera_id = static_cast<uint32_t>(sqlite3_column_int64(statement.get(), 2));
      if (sqlite3_column_type(statement.get(), 3) != SQLITE_NULL) {
        double v[7];
        for (int i = 0; i < 7; ++i) v[i] = sqlite3_column_double(statement.get(), 3 + i);
        image.cam_from_world_prior =
            Rigid3d(Eigen::Quaterniond(v[0], v[1], v[2], v[3]), Eigen::Vector3d(v[4], v[5], v[6]));
      }
      index_of_image[image.image_id] = database.images.size();
      database.images.push_back(image);
    }
  }
  {
    const StatementPtr statement =
        Prepare(handle, "SELECT image_id, cols, data FROM keypoints", path);
    while (sqlite3_step(statement.get()) == SQLITE_ROW) {
      const auto it =
          index_of_image.find(static_cast<uint32_t>(sqlite3_column_int64(statement.get(), 0)));
      if (it == index_of_image.end()) continue;
      const int cols = sqlite3_column_int(statement.get(), 1);
      const std::vector<float> data = ColumnBlob<float>(statement.get(), 2);
      if (cols < 2) continue;
      for (size_t i = 0; i + cols <= data.size(); i += cols) {
        database.images[it->second].keypoints_px.emplace_back(data[i], data[i + 1]);
      }
    }
  }
  std::map<uint64_t, DatabaseMatches> pairs;
  const auto pair_of = [&](uint64_t pair_id) -> DatabaseMatches& {
    DatabaseMatches& pair = pairs[pair_id];
    std::tie(pair.image_id1, pair.image_id2) = PairIdToImagePair(pair_id);
    return pair;
  };
  {
    const StatementPtr statement = Prepare(handle, "SELECT pair_id, data FROM matches", path);
    while (sqlite3_step(statement.get()) == SQLITE_ROW) {
      pair_of(sqlite3_column_int64(statement.get(), 0)).matches =
          MatchesFromBlob(ColumnBlob<uint32_t>(statement.get(), 1));
    }
  }
  {
    const StatementPtr statement =
        Prepare(handle, "SELECT pair_id, data, config FROM two_view_geometries", path);
    while (sqlite3_step(statement.get()) == SQLITE_ROW) {
      DatabaseMatches& pair = pair_of(sqlite3_column_int64(statement.get(), 0));
      pair.inlier_matches = MatchesFromBlob(ColumnBlob<uint32_t>(statement.get(), 1));
      pair.config = static_cast<TwoViewConfig>(sqlite3_column_int(statement.get(), 2));
    }
  }
  for (auto& [pair_id, pair] : pairs) database.pairs.push_back(std::move(pair));
  return database;
}

}  // namespace dpface::colmap
