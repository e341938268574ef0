#include "daemon/web/web_gateway.h"

#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>
#include <httplib.h>
#include <openssl/crypto.h>
#include <nlohmann/json.hpp>

#include "daemon/config/token_hash.h"
#include "daemon/web/grpc_transcoder.h"
#include "daemon/web/web_assets.h"
#include "daemon/web/zarr_files.h"

namespace microvol::daemon {

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

constexpr const char* kCookie = "microvol_session";
// The API's JSON. With its charset named, cpp-httplib leaves it uncompressed whatever the browser
// accepts: brotli at httplib's setting took 260 ms for one 512x512 render's 220 KB, ten times
// the render (measured with Chromium's Accept-Encoding), for a reply that is mostly base64 PNG.
constexpr const char* kJsonType = "application/json; charset=utf-8";
constexpr const char* kCsrfHeader = "X-Microvol-Csrf";
constexpr auto kLoginIdle = std::chrono::hours(12);  // a login unused this long is forgotten
constexpr std::size_t kMaxLogins = 1024;             // the oldest goes beyond this
constexpr int kHttpThreads = 16;  // connections served at once (streams hold one each)

// Who a request is, once its token or login cookie checked out.
struct Caller {
    std::string authorization;  // "Bearer <token>", forwarded to the service
    std::string name;
    Role role = Role::Viewer;
    std::string csrf;  // the login's; empty for a bearer header
};

// Browser logins: a random cookie value standing for a token the user typed once.
class Logins {
  public:
    std::string add(Caller caller) {
        std::lock_guard lock(mutex_);
        if (logins_.size() >= kMaxLogins) {
            auto oldest = logins_.begin();
            for (auto it = logins_.begin(); it != logins_.end(); ++it) {
                if (it->second.lastUse < oldest->second.lastUse) {
                    oldest = it;
                }
            }
            logins_.erase(oldest);
        }
        std::string id = newToken();
        logins_[id] = {std::move(caller), Clock::now()};
        return id;
    }
    std::optional<Caller> find(const std::string& id) {
        std::lock_guard lock(mutex_);
        const auto it = logins_.find(id);
        if (it == logins_.end()) {
            return std::nullopt;
        }
        if (Clock::now() - it->second.lastUse > kLoginIdle) {
            logins_.erase(it);
            return std::nullopt;
        }
        it->second.lastUse = Clock::now();
        return it->second.caller;
    }
    void remove(const std::string& id) {
        std::lock_guard lock(mutex_);
        logins_.erase(id);
    }

  private:
    struct Login {
        Caller caller;
        Clock::time_point lastUse;
    };
    std::mutex mutex_;
    std::map<std::string, Login> logins_;
};

// The HTTP status grpc-gateway and Google's APIs give each gRPC code.
int httpStatus(grpc::StatusCode code) {
    switch (code) {
        case grpc::StatusCode::OK:
            return 200;
        case grpc::StatusCode::CANCELLED:
            return 499;
        case grpc::StatusCode::INVALID_ARGUMENT:
        case grpc::StatusCode::FAILED_PRECONDITION:
        case grpc::StatusCode::OUT_OF_RANGE:
            return 400;
        case grpc::StatusCode::DEADLINE_EXCEEDED:
            return 504;
        case grpc::StatusCode::NOT_FOUND:
            return 404;
        case grpc::StatusCode::ALREADY_EXISTS:
        case grpc::StatusCode::ABORTED:
            return 409;
        case grpc::StatusCode::PERMISSION_DENIED:
            return 403;
        case grpc::StatusCode::UNAUTHENTICATED:
            return 401;
        case grpc::StatusCode::RESOURCE_EXHAUSTED:
            return 429;
        case grpc::StatusCode::UNIMPLEMENTED:
            return 501;
        case grpc::StatusCode::UNAVAILABLE:
            return 503;
        default:
            return 500;
    }
}

const char* codeName(grpc::StatusCode code) {
    static const char* const kNames[] = {"OK",
                                         "CANCELLED",
                                         "UNKNOWN",
                                         "INVALID_ARGUMENT",
                                         "DEADLINE_EXCEEDED",
                                         "NOT_FOUND",
                                         "ALREADY_EXISTS",
                                         "PERMISSION_DENIED",
                                         "RESOURCE_EXHAUSTED",
                                         "FAILED_PRECONDITION",
                                         "ABORTED",
                                         "OUT_OF_RANGE",
                                         "UNIMPLEMENTED",
                                         "INTERNAL",
                                         "UNAVAILABLE",
                                         "DATA_LOSS",
                                         "UNAUTHENTICATED"};
    const auto index = static_cast<std::size_t>(code);
    return index < std::size(kNames) ? kNames[index] : "UNKNOWN";
}

std::string statusJson(grpc::StatusCode code, const std::string& message) {
    return json{{"code", codeName(code)}, {"message", message}}.dump();
}

void answer(httplib::Response& res, grpc::StatusCode code, const std::string& message) {
    res.status = httpStatus(code);
    res.set_content(statusJson(code, message), kJsonType);
}

std::optional<std::string> cookieValue(const httplib::Request& req, std::string_view name) {
    const std::string header = req.get_header_value("Cookie");
    std::size_t at = 0;
    while (at < header.size()) {
        const std::size_t end = std::min(header.find(';', at), header.size());
        std::string_view pair(header.data() + at, end - at);
        while (!pair.empty() && pair.front() == ' ') {
            pair.remove_prefix(1);
        }
        if (pair.size() > name.size() && pair.starts_with(name) && pair[name.size()] == '=') {
            return std::string(pair.substr(name.size() + 1));
        }
        at = end + 1;
    }
    return std::nullopt;
}

bool equalInConstantTime(const std::string& a, const std::string& b) {
    return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace

struct WebGateway::Impl {
    WebGatewayOptions options;
    std::shared_ptr<const TokenTable> tokens;
    GrpcTranscoder transcoder;
    Logins logins;
    std::unique_ptr<httplib::Server> server;
    std::thread thread;
    int port = 0;
    bool tls = false;

    Impl(WebGatewayOptions o, std::shared_ptr<grpc::Channel> channel,
         std::shared_ptr<const TokenTable> t)
        : options(std::move(o)),
          tokens(std::move(t)),
          transcoder(std::move(channel), "microvol.v1.Microvol"),
          tls(!options.tlsCert.empty()) {}

    // A request a browser made for another site's page: refused before anything else.
    static bool crossSite(const httplib::Request& req) {
        if (req.has_header("Origin")) {
            const std::string origin = req.get_header_value("Origin");
            const std::string host = req.get_header_value("Host");
            if (origin != "http://" + host && origin != "https://" + host) {
                return true;
            }
        }
        const std::string site = req.get_header_value("Sec-Fetch-Site");
        return !site.empty() && site != "same-origin" && site != "none";
    }

    // The caller of an API request, or the refusal already written into `res`.
    std::optional<Caller> authenticate(const httplib::Request& req, httplib::Response& res) {
        if (req.has_header("Authorization")) {
            const std::string header = req.get_header_value("Authorization");
            const TokenEntry* entry = tokens->match(header);
            if (entry == nullptr) {
                answer(res, grpc::StatusCode::UNAUTHENTICATED, "microvold: unknown token");
                return std::nullopt;
            }
            return Caller{header, entry->name, entry->role, ""};
        }
        const auto id = cookieValue(req, kCookie);
        auto caller = id ? logins.find(*id) : std::nullopt;
        if (!caller) {
            answer(res, grpc::StatusCode::UNAUTHENTICATED,
                   "microvold: log in with a token (or send 'Authorization: Bearer <token>')");
            return std::nullopt;
        }
        if (!equalInConstantTime(req.get_header_value(kCsrfHeader), caller->csrf)) {
            answer(res, grpc::StatusCode::PERMISSION_DENIED,
                   fmt::format("microvold: a request with the login cookie needs the {} header "
                               "of the login",
                               kCsrfHeader));
            return std::nullopt;
        }
        return caller;
    }

    void login(const httplib::Request& req, httplib::Response& res) {
        json body = json::parse(req.body, nullptr, false);
        if (!body.is_object() || !body.contains("token") || !body["token"].is_string()) {
            answer(res, grpc::StatusCode::INVALID_ARGUMENT,
                   "login: the body must be {\"token\": \"<token>\"}");
            return;
        }
        const std::string authorization = "Bearer " + body["token"].get<std::string>();
        const TokenEntry* entry = tokens->match(authorization);
        if (entry == nullptr) {
            answer(res, grpc::StatusCode::UNAUTHENTICATED, "login: unknown token");
            return;
        }
        Caller caller{authorization, entry->name, entry->role, newToken()};
        const std::string id = logins.add(caller);
        res.set_header("Set-Cookie", fmt::format("{}={}; Path=/; HttpOnly; SameSite=Strict{}",
                                                 kCookie, id, tls ? "; Secure" : ""));
        res.set_content(whoami(caller), kJsonType);
    }

    static std::string whoami(const Caller& caller) {
        return json{{"name", caller.name},
                    {"role", std::string(roleName(caller.role))},
                    {"csrf", caller.csrf}}
            .dump();
    }

    void callMethod(const httplib::Request& req, httplib::Response& res) {
        const std::string name = req.matches[1];
        const auto* method = transcoder.method(name);
        if (method == nullptr || method->client_streaming()) {
            answer(res, grpc::StatusCode::NOT_FOUND,
                   fmt::format("microvold has no method '{}' (its methods: "
                               "proto/microvol/v1/microvol.proto)",
                               name));
            return;
        }
        const auto caller = authenticate(req, res);
        if (!caller) {
            return;
        }
        if (requiredRole(name) == Role::Operator && caller->role != Role::Operator) {
            answer(res, grpc::StatusCode::PERMISSION_DENIED,
                   fmt::format("microvold: token '{}' ({}) may not call {}: it needs the operator "
                               "role",
                               caller->name, roleName(caller->role), name));
            return;
        }
        const Metadata metadata{{"authorization", caller->authorization},
                                {"microvol-client", "web: " + caller->name}};
        if (!method->server_streaming()) {
            std::string reply;
            const auto status =
                transcoder.call(*method, req.body, metadata, [&](const std::string& message) {
                    reply = message;
                    return true;
                });
            if (!status.ok()) {
                answer(res, status.error_code(), status.error_message());
                return;
            }
            res.set_content(reply, kJsonType);
            return;
        }
        // A stream: the call runs while the response is written, and ends when the browser goes.
        res.set_header("X-Accel-Buffering", "no");
        res.set_chunked_content_provider(
            "text/event-stream",
            [this, method, body = req.body, metadata](std::size_t, httplib::DataSink& sink) {
                const auto status = transcoder.call(
                    *method, body, metadata,
                    [&](const std::string& message) {
                        const std::string event = "data: " + message + "\n\n";
                        return sink.write(event.data(), event.size());
                    },
                    [&] {  // an SSE comment: writing it finds a browser that went away
                        static constexpr std::string_view kKeepAlive = ": keep-alive\n\n";
                        return sink.write(kKeepAlive.data(), kKeepAlive.size());
                    });
                const std::string end = "event: status\ndata: " +
                                        statusJson(status.error_code(), status.error_message()) +
                                        "\n\n";
                sink.write(end.data(), end.size());
                sink.done();
                return true;
            });
    }

    // A store file for a viewer on any site: CORS without credentials, ranges by httplib.
    void zarrFile(const httplib::Request& req, httplib::Response& res) {
        res.set_header("Access-Control-Allow-Origin", "*");
        res.set_header("Access-Control-Expose-Headers", "Content-Length, Content-Range");
        if (!options.publicZarr) {
            // Any role reads; a GET changes nothing, so the login cookie needs no CSRF value.
            const auto id = cookieValue(req, kCookie);
            const bool known = req.has_header("Authorization")
                                   ? tokens->match(req.get_header_value("Authorization")) != nullptr
                                   : id && logins.find(*id);
            if (!known) {
                answer(res, grpc::StatusCode::UNAUTHENTICATED,
                       "microvold: OME-Zarr stores need a token ('Authorization: Bearer <token>')");
                return;
            }
        }
        const std::filesystem::path host = "/" + std::string(req.matches[1]);
        auto bytes = readZarrFile(*options.zarrRoots, host);
        if (!bytes) {
            answer(res, grpc::StatusCode::NOT_FOUND, bytes.error().message());
            return;
        }
        res.set_header("Accept-Ranges", "bytes");
        res.set_content(std::move(*bytes), std::string(zarrContentType(host)));
    }

    void routes() {
        auto& s = *server;
        s.set_payload_max_length(options.maxRequestBytes);
        s.set_keep_alive_timeout(1);  // an idle browser connection never holds up a shutdown
        s.new_task_queue = [] { return new httplib::ThreadPool(kHttpThreads); };
        s.set_default_headers({{"X-Content-Type-Options", "nosniff"},
                               {"X-Frame-Options", "DENY"},
                               {"Referrer-Policy", "no-referrer"},
                               {"Cache-Control", "no-store"}});
        s.set_pre_routing_handler([](const httplib::Request& req, httplib::Response& res) {
            if (req.path.starts_with("/api/") && crossSite(req)) {
                answer(res, grpc::StatusCode::PERMISSION_DENIED,
                       "microvold: a request from another site's page is refused");
                return httplib::Server::HandlerResponse::Handled;
            }
            return httplib::Server::HandlerResponse::Unhandled;
        });
        s.set_exception_handler([](const httplib::Request& req, httplib::Response& res,
                                   std::exception_ptr) {
            answer(res, grpc::StatusCode::INTERNAL,
                   fmt::format("microvold: {} {} failed inside the daemon", req.method, req.path));
        });
        s.Get(R"(/|/[a-z_\-]+\.(html|js|css|svg))",
              [](const httplib::Request& req, httplib::Response& res) {
                  const WebAsset* asset = findWebAsset(req.path == "/" ? "/index.html" : req.path);
                  if (asset == nullptr) {
                      answer(res, grpc::StatusCode::NOT_FOUND, "no such page: " + req.path);
                      return;
                  }
                  res.set_header("Content-Security-Policy",
                                 "default-src 'self'; img-src 'self' data: blob:; "
                                 "frame-ancestors 'none'; base-uri 'none'; form-action 'self'");
                  res.set_content(std::string(asset->bytes), std::string(asset->contentType));
              });
        s.Post("/api/login",
               [this](const httplib::Request& req, httplib::Response& res) { login(req, res); });
        s.Get("/api/whoami", [this](const httplib::Request& req, httplib::Response& res) {
            const auto id = cookieValue(req, kCookie);
            const auto caller = id ? logins.find(*id) : std::nullopt;
            if (!caller) {
                answer(res, grpc::StatusCode::UNAUTHENTICATED, "not logged in");
                return;
            }
            res.set_content(whoami(*caller), kJsonType);
        });
        s.Post("/api/logout", [this](const httplib::Request& req, httplib::Response& res) {
            if (const auto id = cookieValue(req, kCookie)) {
                logins.remove(*id);
            }
            res.set_header("Set-Cookie", fmt::format("{}=; Path=/; Max-Age=0", kCookie));
            res.set_content("{}", kJsonType);
        });
        if (options.zarrRoots != nullptr) {
            s.Options(R"(/zarr/.*)", [](const httplib::Request&, httplib::Response& res) {
                res.set_header("Access-Control-Allow-Origin", "*");
                res.set_header("Access-Control-Allow-Methods", "GET, HEAD");
                res.set_header("Access-Control-Allow-Headers", "Authorization, Range");
                res.set_header("Access-Control-Max-Age", "600");
                res.status = 204;
            });
            s.Get(R"(/zarr/(.+))", [this](const httplib::Request& req, httplib::Response& res) {
                zarrFile(req, res);
            });
        }
        s.Post(R"(/api/v1/([A-Za-z]+))", [this](const httplib::Request& req,
                                                httplib::Response& res) { callMethod(req, res); });
    }
};

WebGateway::WebGateway(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

WebGateway::~WebGateway() {
    stop();
}

Result<std::unique_ptr<WebGateway>> WebGateway::start(const WebGatewayOptions& options,
                                                      std::shared_ptr<grpc::Channel> channel,
                                                      std::shared_ptr<const TokenTable> tokens) {
    auto impl = std::make_unique<Impl>(options, std::move(channel), std::move(tokens));
    if (impl->tls) {
        impl->server =
            std::make_unique<httplib::SSLServer>(options.tlsCert.c_str(), options.tlsKey.c_str());
    } else {
        impl->server = std::make_unique<httplib::Server>();
    }
    if (!impl->server->is_valid()) {
        return fail(ErrorCode::InvalidArgument,
                    "web interface: cannot use the TLS certificate {} and key {}", options.tlsCert,
                    options.tlsKey);
    }
    impl->routes();
    impl->port = options.port == 0
                     ? impl->server->bind_to_any_port(options.host)
                     : (impl->server->bind_to_port(options.host, options.port) ? options.port : -1);
    if (impl->port <= 0) {
        return fail(ErrorCode::Unavailable, "web interface: cannot listen on {}:{}", options.host,
                    options.port);
    }
    auto* server = impl->server.get();
    impl->thread = std::thread([server] { server->listen_after_bind(); });
    return std::unique_ptr<WebGateway>(new WebGateway(std::move(impl)));
}

int WebGateway::port() const {
    return impl_->port;
}

void WebGateway::stop() {
    if (!impl_->thread.joinable()) {
        return;
    }
    impl_->transcoder.cancel();
    impl_->server->stop();
    impl_->thread.join();
}

}  // namespace microvol::daemon
