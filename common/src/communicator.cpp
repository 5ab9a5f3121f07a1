#include "cosim/common/communicator.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>

#include "cosim/common/error.hpp"

#ifdef COSIM_HAVE_MPI
#include <mpi.h>
#endif

namespace cosim {

// ---- reductions (rank order) ----

std::vector<double> Communicator::sum(const std::vector<double>& values) const {
  const std::vector<double> all = all_gather(values);
  std::vector<double> total(values.size(), 0.0);
  for (int r = 0; r < size(); ++r) {
    for (std::size_t k = 0; k < values.size(); ++k) total[k] += all[static_cast<std::size_t>(r) * values.size() + k];
  }
  return total;
}

double Communicator::min(double value) const {
  const std::vector<double> all = all_gather(std::vector<double>{value});
  return *std::min_element(all.begin(), all.end());
}

double Communicator::max(double value) const {
  const std::vector<double> all = all_gather(std::vector<double>{value});
  return *std::max_element(all.begin(), all.end());
}

std::int64_t Communicator::min(std::int64_t value) const {
  const std::vector<std::int64_t> all = all_gather(std::vector<std::int64_t>{value});
  return *std::min_element(all.begin(), all.end());
}

std::int64_t Communicator::max(std::int64_t value) const {
  const std::vector<std::int64_t> all = all_gather(std::vector<std::int64_t>{value});
  return *std::max_element(all.begin(), all.end());
}

std::int64_t Communicator::sum(std::int64_t value) const {
  std::int64_t total = 0;
  for (const std::int64_t v : all_gather(std::vector<std::int64_t>{value})) total += v;
  return total;
}

std::vector<double> Communicator::fold_in_rank_order(std::vector<double> start,
                                                     const std::function<void(std::vector<double>&)>& fold) const {
  std::vector<double> running = std::move(start);
  const std::size_t n = running.size();
  if (rank() > 0) exchange({}, {{rank() - 1, running.data(), n}});
  fold(running);
  require(running.size() == n, "Communicator::fold_in_rank_order: the fold changed the number of values");
  if (rank() + 1 < size()) exchange({{rank() + 1, running.data(), n}}, {});
  const std::vector<double> all = all_gather(running);  // the last rank's values are the result
  return {all.end() - static_cast<std::ptrdiff_t>(n), all.end()};
}

std::vector<double> Communicator::gather_rows(std::size_t n_rows, std::size_t per_row,
                                              const std::function<bool(std::size_t)>& computes,
                                              const std::function<void(std::size_t, double*)>& values,
                                              int root) const {
  std::vector<double> mine;  // [i, the row's values] for each row this rank computes
  for (std::size_t i = 0; i < n_rows; ++i) {
    if (!computes(i)) continue;
    mine.push_back(static_cast<double>(i));
    mine.resize(mine.size() + per_row);
    values(i, mine.data() + mine.size() - per_row);
  }
  const std::vector<std::vector<double>> all = gather(mine, root);
  if (rank() != root) return {};
  std::vector<double> table(n_rows * per_row);
  std::vector<std::uint8_t> received(n_rows, 0);
  for (const std::vector<double>& part : all) {
    for (std::size_t j = 0; j + per_row + 1 <= part.size(); j += per_row + 1) {
      const auto i = static_cast<std::size_t>(part[j]);
      require(i < n_rows && received[i] == 0, "Communicator::gather_rows: row " + std::to_string(i) +
                                                  " sent twice or out of range");
      received[i] = 1;
      std::copy_n(part.begin() + static_cast<std::ptrdiff_t>(j + 1), per_row,
                  table.begin() + static_cast<std::ptrdiff_t>(i * per_row));
    }
  }
  const auto n_received = static_cast<std::size_t>(std::count(received.begin(), received.end(), std::uint8_t{1}));
  require(n_received == n_rows, "Communicator::gather_rows: the ranks computed " + std::to_string(n_received) +
                                    " of the " + std::to_string(n_rows) + " rows");
  return table;
}

// ---- serial ----

std::vector<std::vector<double>> SerialCommunicator::gather(const std::vector<double>& values, int /*root*/) const {
  return {values};
}

void SerialCommunicator::exchange(const std::vector<Message>& sends, const std::vector<Message>& receives) const {
  require(sends.empty() && receives.empty(), "SerialCommunicator: an exchange with another rank in a serial run");
}

void SerialCommunicator::exchange_int64(const std::vector<Message>& sends, const std::vector<Message>& receives) const {
  exchange(sends, receives);
}

void SerialCommunicator::abort(const std::string& message, int code) const {
  std::fprintf(stderr, "%s\n", message.c_str());
  std::exit(code);
}

bool started_by_mpi_launcher() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

#ifdef COSIM_HAVE_MPI

namespace {

void check(int code, const char* what) {
  if (code == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(code, text, &length);
  throw Error(std::string(what) + " failed: " + std::string(text, static_cast<std::size_t>(length)));
}

int as_count(std::size_t n) {
  require(n <= static_cast<std::size_t>(std::numeric_limits<int>::max()),
          "MPI message of " + std::to_string(n) + " entries: above MPI's int count");
  return static_cast<int>(n);
}

class MpiCommunicator final : public Communicator {
 public:
  MpiCommunicator() {
    int initialised = 0;
    MPI_Initialized(&initialised);
    if (!initialised) {
      int provided = 0;
      // The solvers call MPI from the main thread only (OpenMP threads never do).
      check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
      owns_mpi_ = true;
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    char version[MPI_MAX_LIBRARY_VERSION_STRING];
    int length = 0;
    MPI_Get_library_version(version, &length);
    std::string text(version, static_cast<std::size_t>(length));
    description_ = "MPI (" + text.substr(0, text.find_first_of(",\n")) + ")";
  }
  ~MpiCommunicator() override {
    int finalised = 0;
    MPI_Finalized(&finalised);
    if (owns_mpi_ && !finalised) MPI_Finalize();
  }
  MpiCommunicator(const MpiCommunicator&) = delete;
  MpiCommunicator& operator=(const MpiCommunicator&) = delete;

  [[nodiscard]] int rank() const override { return rank_; }
  [[nodiscard]] int size() const override { return size_; }
  [[nodiscard]] std::string description() const override { return description_; }

  [[nodiscard]] std::vector<double> all_gather(const std::vector<double>& values) const override {
    std::vector<double> all(values.size() * static_cast<std::size_t>(size_));
    check(MPI_Allgather(values.data(), as_count(values.size()), MPI_DOUBLE, all.data(), as_count(values.size()),
                        MPI_DOUBLE, MPI_COMM_WORLD),
          "MPI_Allgather");
    return all;
  }
  [[nodiscard]] std::vector<std::int64_t> all_gather(const std::vector<std::int64_t>& values) const override {
    std::vector<std::int64_t> all(values.size() * static_cast<std::size_t>(size_));
    check(MPI_Allgather(values.data(), as_count(values.size()), MPI_INT64_T, all.data(), as_count(values.size()),
                        MPI_INT64_T, MPI_COMM_WORLD),
          "MPI_Allgather");
    return all;
  }
  [[nodiscard]] std::vector<std::vector<double>> gather(const std::vector<double>& values, int root) const override {
    const int count = as_count(values.size());
    std::vector<int> counts(static_cast<std::size_t>(size_), 0);
    check(MPI_Gather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, root, MPI_COMM_WORLD), "MPI_Gather");
    std::vector<int> offsets(static_cast<std::size_t>(size_), 0);
    std::size_t total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[static_cast<std::size_t>(r)] = as_count(total);
      total += static_cast<std::size_t>(counts[static_cast<std::size_t>(r)]);
    }
    std::vector<double> all(rank_ == root ? total : 0);
    check(MPI_Gatherv(values.data(), count, MPI_DOUBLE, all.data(), counts.data(), offsets.data(), MPI_DOUBLE, root,
                      MPI_COMM_WORLD),
          "MPI_Gatherv");
    std::vector<std::vector<double>> out;
    if (rank_ != root) return out;
    for (int r = 0; r < size_; ++r) {
      const auto begin = all.begin() + offsets[static_cast<std::size_t>(r)];
      out.emplace_back(begin, begin + counts[static_cast<std::size_t>(r)]);
    }
    return out;
  }
  [[nodiscard]] std::vector<std::vector<double>> all_gather_variable(const std::vector<double>& values) const override {
    const int count = as_count(values.size());
    std::vector<int> counts(static_cast<std::size_t>(size_), 0);
    check(MPI_Allgather(&count, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD), "MPI_Allgather");
    std::vector<int> offsets(static_cast<std::size_t>(size_), 0);
    std::size_t total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[static_cast<std::size_t>(r)] = as_count(total);
      total += static_cast<std::size_t>(counts[static_cast<std::size_t>(r)]);
    }
    std::vector<double> all(total);
    check(MPI_Allgatherv(values.data(), count, MPI_DOUBLE, all.data(), counts.data(), offsets.data(), MPI_DOUBLE,
                         MPI_COMM_WORLD),
          "MPI_Allgatherv");
    std::vector<std::vector<double>> out;
    for (int r = 0; r < size_; ++r) {
      const auto begin = all.begin() + offsets[static_cast<std::size_t>(r)];
      out.emplace_back(begin, begin + counts[static_cast<std::size_t>(r)]);
    }
    return out;
  }
  void broadcast(std::vector<std::uint8_t>& bytes, int root) const override {
    std::uint64_t n = bytes.size();
    check(MPI_Bcast(&n, 1, MPI_UINT64_T, root, MPI_COMM_WORLD), "MPI_Bcast");
    bytes.resize(static_cast<std::size_t>(n));
    check(MPI_Bcast(bytes.data(), as_count(bytes.size()), MPI_BYTE, root, MPI_COMM_WORLD), "MPI_Bcast");
  }
  void barrier() const override { check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier"); }

  void exchange(const std::vector<Message>& sends, const std::vector<Message>& receives) const override {
    post(sends, receives, MPI_DOUBLE);
  }
  void exchange_int64(const std::vector<Message>& sends, const std::vector<Message>& receives) const override {
    post(sends, receives, MPI_INT64_T);
  }

  [[noreturn]] void abort(const std::string& message, int code) const override {
    std::fprintf(stderr, "%s\n", message.c_str());
    std::fflush(stderr);
    MPI_Abort(MPI_COMM_WORLD, code);
    std::exit(code);  // not reached
  }

 private:
  void post(const std::vector<Message>& sends, const std::vector<Message>& receives, MPI_Datatype type) const {
    requests_.assign(sends.size() + receives.size(), MPI_REQUEST_NULL);
    constexpr int kTag = 17;
    std::size_t k = 0;
    for (const Message& m : receives) {
      check(MPI_Irecv(m.data, as_count(m.count), type, m.peer, kTag, MPI_COMM_WORLD, &requests_[k++]), "MPI_Irecv");
    }
    for (const Message& m : sends) {
      check(MPI_Isend(m.data, as_count(m.count), type, m.peer, kTag, MPI_COMM_WORLD, &requests_[k++]), "MPI_Isend");
    }
    check(MPI_Waitall(as_count(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE), "MPI_Waitall");
  }

  int rank_ = 0, size_ = 1;
  bool owns_mpi_ = false;
  std::string description_;
  mutable std::vector<MPI_Request> requests_;
};

}  // namespace

#endif  // COSIM_HAVE_MPI

const Communicator& world() {
  static std::once_flag once;
  static std::unique_ptr<Communicator> communicator;
  std::call_once(once, [] {
    if (started_by_mpi_launcher()) {
#ifdef COSIM_HAVE_MPI
      communicator = std::make_unique<MpiCommunicator>();
#else
      throw Error("this process was started by an MPI launcher (mpirun), but this build has no MPI: configure with "
                  "-DCOSIM_MPI=ON and Debian's libopenmpi-dev installed");
#endif
    } else {
      communicator = std::make_unique<SerialCommunicator>();
    }
  });
  return *communicator;
}

}  // namespace cosim
