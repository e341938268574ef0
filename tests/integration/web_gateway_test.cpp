// The browser interface's HTTP/JSON gateway (daemon/web/web_gateway.h) on the real microvold,
// with a real HTTP client (cpp-httplib's): the page and its headers, JSON transcoded to the very
// gRPC methods (a render through the gateway is byte-identical to one over the Unix socket),
// errors with their gRPC code and message, tokens and roles, the login cookie and its CSRF value,
// cross-site requests, body limits, and streams as server-sent events, also across a shutdown.

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>

#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/scratch.h"
#include "tests/support/web_daemon.h"

namespace microvol {
namespace {

using nlohmann::json;
using testing::fileBytes;
using testing::WebDaemon;

constexpr const char* kJson = "application/json";

class WebGatewayTest : public ::testing::Test {
  protected:
    void SetUp() override { ASSERT_TRUE(web_.ready()); }

    httplib::Client client() const {
        httplib::Client c("127.0.0.1", web_.port());
        c.set_read_timeout(60);
        return c;
    }
    static httplib::Headers bearer(const std::string& token) {
        return {{"Authorization", "Bearer " + token}};
    }
    httplib::Result post(const std::string& method, const json& body,
                         const httplib::Headers& headers = bearer(WebDaemon::kOperatorToken)) {
        return client().Post(("/api/v1/" + method).c_str(), headers, body.dump(), kJson);
    }
    static json bodyOf(const httplib::Result& r) { return json::parse(r->body); }

    WebDaemon web_{2};
};

TEST_F(WebGatewayTest, ThePageComesWithItsSecurityHeaders) {
    auto page = client().Get("/");
    ASSERT_TRUE(page);
    EXPECT_EQ(page->status, 200);
    EXPECT_NE(page->body.find("<title>microvol</title>"), std::string::npos);
    EXPECT_EQ(page->get_header_value("Content-Type"), "text/html; charset=utf-8");
    EXPECT_NE(page->get_header_value("Content-Security-Policy").find("default-src 'self'"),
              std::string::npos);
    EXPECT_EQ(page->get_header_value("X-Frame-Options"), "DENY");
    auto script = client().Get("/app.js");
    ASSERT_TRUE(script);
    EXPECT_EQ(script->status, 200);
    EXPECT_EQ(script->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
    EXPECT_NE(script->body.find("/api/v1/"), std::string::npos);
    auto missing = client().Get("/nothing.js");
    ASSERT_TRUE(missing);
    EXPECT_EQ(missing->status, 404);
}

TEST_F(WebGatewayTest, JsonReachesTheSameMethodsAsGrpc) {
    auto info = post("GetServerInfo", json::object());
    ASSERT_TRUE(info);
    ASSERT_EQ(info->status, 200) << info->body;
    EXPECT_EQ(bodyOf(info)["api_version"], "v1");

    auto listed = post("ListSlices", {{"session_id", web_.session()}});
    ASSERT_TRUE(listed);
    ASSERT_EQ(listed->status, 200) << listed->body;
    v1::ListSlicesRequest request;
    request.set_session_id(web_.session());
    v1::ListSlicesResponse direct;
    ASSERT_TRUE(web_.daemon().stub().ListSlices(testing::context().get(), request, &direct).ok());
    const json slices = bodyOf(listed)["slices"];
    ASSERT_EQ(slices.size(), static_cast<std::size_t>(direct.slices_size()));
    for (int k = 0; k < direct.slices_size(); ++k) {
        // Protobuf's JSON mapping: int64 as a string, field names as in the .proto.
        EXPECT_EQ(slices[k]["id"], std::to_string(direct.slices(k).id()));
        EXPECT_EQ(slices[k]["thickness_um"], direct.slices(k).thickness_um());
    }

    // One render both ways: the same bytes (the renderer is deterministic).
    const json parameters = {{"width", 96}, {"height", 64}, {"azimuth_deg", 40}};
    auto rendered = post("Render", {{"session_id", web_.session()}, {"parameters", parameters}});
    ASSERT_TRUE(rendered);
    ASSERT_EQ(rendered->status, 200) << rendered->body.substr(0, 300);
    v1::RenderRequest render;
    render.set_session_id(web_.session());
    render.mutable_parameters()->set_width(96);
    render.mutable_parameters()->set_height(64);
    render.mutable_parameters()->set_azimuth_deg(40);
    v1::RenderResponse grpcRender;
    ASSERT_TRUE(web_.daemon().stub().Render(testing::context().get(), render, &grpcRender).ok());
    // Not compressed for a browser that accepts it (brotli cost ten renders: bench/README.md).
    auto accepting = bearer(WebDaemon::kOperatorToken);
    accepting.emplace("Accept-Encoding", "gzip, deflate, br");
    auto plain =
        post("Render", {{"session_id", web_.session()}, {"parameters", parameters}}, accepting);
    ASSERT_TRUE(plain);
    EXPECT_EQ(plain->status, 200);
    EXPECT_FALSE(plain->has_header("Content-Encoding"))
        << plain->get_header_value("Content-Encoding");
    v1::RenderResponse webRender;  // the JSON read by protobuf itself
    ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(rendered->body, &webRender).ok());
    EXPECT_EQ(webRender.png(), grpcRender.png());
    EXPECT_EQ(webRender.volume_version(), grpcRender.volume_version());
    const std::string& bytes = grpcRender.png();
    const cv::Mat image = cv::imdecode(
        cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
        cv::IMREAD_UNCHANGED);
    EXPECT_EQ(image.cols, 96);
    EXPECT_EQ(image.rows, 64);
}

TEST_F(WebGatewayTest, ErrorsKeepTheirGrpcCodeAndMessage) {
    auto missing = post("GetSession", {{"id", 999}});
    ASSERT_TRUE(missing);
    EXPECT_EQ(missing->status, 404);
    v1::GetSessionRequest request;
    request.set_id(999);
    v1::Session session;
    const auto direct =
        web_.daemon().stub().GetSession(testing::context().get(), request, &session);
    EXPECT_EQ(bodyOf(missing)["code"], "NOT_FOUND");
    EXPECT_EQ(bodyOf(missing)["message"], direct.error_message());

    auto wrongType = post("GetSession", {{"id", "seven"}});
    ASSERT_TRUE(wrongType);
    EXPECT_EQ(wrongType->status, 400);
    EXPECT_EQ(bodyOf(wrongType)["code"], "INVALID_ARGUMENT");
    EXPECT_NE(bodyOf(wrongType)["message"].get<std::string>().find("GetSession"),
              std::string::npos);
    auto notJson =
        client().Post("/api/v1/GetSession", bearer(WebDaemon::kOperatorToken), "{\"id\": ", kJson);
    ASSERT_TRUE(notJson);
    EXPECT_EQ(notJson->status, 400);

    auto invalid = post("CaptureSlice", {{"session_id", web_.session()}, {"thickness_um", -3}});
    ASSERT_TRUE(invalid);
    EXPECT_EQ(invalid->status, 400);
    EXPECT_NE(bodyOf(invalid)["message"].get<std::string>().find("-3"), std::string::npos)
        << invalid->body;

    auto unknown = post("DropEverything", json::object());
    ASSERT_TRUE(unknown);
    EXPECT_EQ(unknown->status, 404);
    EXPECT_NE(unknown->body.find("DropEverything"), std::string::npos);
}

TEST_F(WebGatewayTest, EveryCallNeedsATokenWithTheRightRole) {
    auto anonymous = post("ListSessions", json::object(), {});
    ASSERT_TRUE(anonymous);
    EXPECT_EQ(anonymous->status, 401);
    auto unknown = post("ListSessions", json::object(), bearer("guessed-token"));
    ASSERT_TRUE(unknown);
    EXPECT_EQ(unknown->status, 401);
    EXPECT_EQ(bodyOf(unknown)["code"], "UNAUTHENTICATED");

    // A viewer looks and renders, and may not capture: refused before the daemon acts.
    const auto viewer = bearer(WebDaemon::kViewerToken);
    auto listed = post("ListSlices", {{"session_id", web_.session()}}, viewer);
    ASSERT_TRUE(listed);
    EXPECT_EQ(listed->status, 200);
    auto capture = post("CaptureSlice", {{"session_id", web_.session()}}, viewer);
    ASSERT_TRUE(capture);
    EXPECT_EQ(capture->status, 403);
    EXPECT_NE(bodyOf(capture)["message"].get<std::string>().find("'wall-screen' (viewer)"),
              std::string::npos)
        << capture->body;
    auto after = post("ListSlices", {{"session_id", web_.session()}}, viewer);
    ASSERT_TRUE(after);
    EXPECT_EQ(bodyOf(after)["slices"].size(), 2u);

    // An operator captures, and holds the capture lease as the token's name.
    auto captured = post("CaptureSlice", {{"session_id", web_.session()}});
    ASSERT_TRUE(captured);
    EXPECT_EQ(captured->status, 200) << captured->body;
    EXPECT_EQ(bodyOf(captured)["index"], 2);
    v1::CaptureSliceRequest local;
    local.set_session_id(web_.session());
    v1::Slice slice;
    const auto held = web_.daemon().stub().CaptureSlice(testing::context().get(), local, &slice);
    EXPECT_EQ(held.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(held.error_message().find("(token bench)"), std::string::npos)
        << held.error_message();
}

TEST_F(WebGatewayTest, TheLoginCookieNeedsItsCsrfValue) {
    auto c = client();
    auto wrong = c.Post("/api/login", json{{"token", "guessed"}}.dump(), kJson);
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 401);
    auto login = c.Post("/api/login", json{{"token", WebDaemon::kViewerToken}}.dump(), kJson);
    ASSERT_TRUE(login);
    ASSERT_EQ(login->status, 200) << login->body;
    const std::string setCookie = login->get_header_value("Set-Cookie");
    EXPECT_NE(setCookie.find("HttpOnly"), std::string::npos);
    EXPECT_NE(setCookie.find("SameSite=Strict"), std::string::npos);
    const std::string cookie = setCookie.substr(0, setCookie.find(';'));
    const json who = json::parse(login->body);
    EXPECT_EQ(who["name"], "wall-screen");
    EXPECT_EQ(who["role"], "viewer");
    const std::string csrf = who["csrf"];
    ASSERT_EQ(csrf.size(), 64u);

    auto withoutCsrf = post("ListSessions", json::object(), {{"Cookie", cookie}});
    ASSERT_TRUE(withoutCsrf);
    EXPECT_EQ(withoutCsrf->status, 403);
    EXPECT_NE(withoutCsrf->body.find("X-Microvol-Csrf"), std::string::npos);
    std::string forged = csrf;
    forged[0] = forged[0] == 'a' ? 'b' : 'a';
    auto forgedCsrf =
        post("ListSessions", json::object(), {{"Cookie", cookie}, {"X-Microvol-Csrf", forged}});
    ASSERT_TRUE(forgedCsrf);
    EXPECT_EQ(forgedCsrf->status, 403);
    auto ok = post("ListSessions", json::object(), {{"Cookie", cookie}, {"X-Microvol-Csrf", csrf}});
    ASSERT_TRUE(ok);
    EXPECT_EQ(ok->status, 200);
    auto whoami = c.Get("/api/whoami", {{"Cookie", cookie}});
    ASSERT_TRUE(whoami);
    EXPECT_EQ(json::parse(whoami->body)["csrf"], csrf);

    auto logout = c.Post("/api/logout", {{"Cookie", cookie}}, "", kJson);
    ASSERT_TRUE(logout);
    auto afterLogout =
        post("ListSessions", json::object(), {{"Cookie", cookie}, {"X-Microvol-Csrf", csrf}});
    ASSERT_TRUE(afterLogout);
    EXPECT_EQ(afterLogout->status, 401);
}

TEST_F(WebGatewayTest, RequestsFromAnotherSitesPageAreRefused) {
    auto headers = bearer(WebDaemon::kOperatorToken);
    headers.emplace("Origin", "http://evil.example");
    auto foreign = post("CaptureSlice", {{"session_id", web_.session()}}, headers);
    ASSERT_TRUE(foreign);
    EXPECT_EQ(foreign->status, 403);
    auto marked = bearer(WebDaemon::kOperatorToken);
    marked.emplace("Sec-Fetch-Site", "cross-site");
    auto crossSite = post("CaptureSlice", {{"session_id", web_.session()}}, marked);
    ASSERT_TRUE(crossSite);
    EXPECT_EQ(crossSite->status, 403);
    auto login = client().Post("/api/login", {{"Origin", "http://evil.example"}},
                               json{{"token", WebDaemon::kOperatorToken}}.dump(), kJson);
    ASSERT_TRUE(login);
    EXPECT_EQ(login->status, 403);
    EXPECT_TRUE(login->get_header_value("Set-Cookie").empty());
    auto listed = post("ListSlices", {{"session_id", web_.session()}});
    ASSERT_TRUE(listed);
    EXPECT_EQ(bodyOf(listed)["slices"].size(), 2u);  // nothing was captured

    auto own = bearer(WebDaemon::kOperatorToken);
    own.emplace("Origin", web_.url().substr(0, web_.url().size() - 1));
    own.emplace("Sec-Fetch-Site", "same-origin");
    auto sameOrigin = post("ListSessions", json::object(), own);
    ASSERT_TRUE(sameOrigin);
    EXPECT_EQ(sameOrigin->status, 200);
    EXPECT_TRUE(sameOrigin->get_header_value("Access-Control-Allow-Origin").empty());
}

TEST_F(WebGatewayTest, ABodyOverTheLimitIsRefused) {
    const std::string huge(97u << 20, ' ');  // past the 96 MiB limit
    auto refused =
        client().Post("/api/v1/ListSessions", bearer(WebDaemon::kOperatorToken), huge, kJson);
    if (refused) {
        EXPECT_EQ(refused->status, 413);
    }  // else the daemon closed the connection while the body was still being sent
    auto fine = post("ListSessions", json::object());
    ASSERT_TRUE(fine);
    EXPECT_EQ(fine->status, 200);  // and it still serves
}

TEST_F(WebGatewayTest, StreamsArriveAsServerSentEventsAndEndAtShutdown) {
    std::string received;
    std::mutex mutex;
    std::condition_variable arrived;
    std::thread watcher([&] {
        httplib::Client c("127.0.0.1", web_.port());
        c.set_read_timeout(60);
        httplib::Request request;  // a POST whose response is read as it arrives
        request.method = "POST";
        request.path = "/api/v1/WatchEvents";
        request.headers = bearer(WebDaemon::kOperatorToken);
        request.headers.emplace("Content-Type", kJson);
        request.body = json{{"session_id", web_.session()}}.dump();
        request.content_receiver = [&](const char* data, std::size_t length, std::uint64_t,
                                       std::uint64_t) {
            std::lock_guard lock(mutex);
            received.append(data, length);
            arrived.notify_all();
            return true;
        };
        c.send(request);
    });
    struct Joined {  // however the test ends, the stream ends (the daemon stops) and is joined
        testing::WebDaemon& web;
        std::thread& thread;
        ~Joined() {
            if (thread.joinable()) {
                web.daemon().kill();
                thread.join();
            }
        }
    } joined{web_, watcher};
    const auto saw = [&](const std::string& text) {
        std::unique_lock lock(mutex);
        return arrived.wait_for(lock, std::chrono::seconds(30),
                                [&] { return received.find(text) != std::string::npos; });
    };
    ASSERT_TRUE(saw("\"kind\":\"watching\""));
    auto captured = post("CaptureSlice", {{"session_id", web_.session()}});
    ASSERT_TRUE(captured);
    ASSERT_EQ(captured->status, 200) << captured->body;
    EXPECT_TRUE(saw("\"kind\":\"committed\""));
    {
        std::lock_guard lock(mutex);
        const auto event = received.rfind("data: {", received.find("\"kind\":\"committed\""));
        ASSERT_NE(event, std::string::npos);
        const json committed =
            json::parse(received.substr(event + 6, received.find("\n\n", event) - event - 6));
        EXPECT_EQ(committed["slice_index"], bodyOf(captured)["index"]);
        EXPECT_EQ(committed["session_id"], std::to_string(web_.session()));
    }
    // SIGTERM with the stream open: it ends with its status, and the daemon stops in time.
    const auto stopping = std::chrono::steady_clock::now();
    EXPECT_EQ(web_.daemon().stop(), 0);
    EXPECT_LT(std::chrono::steady_clock::now() - stopping, std::chrono::seconds(3));
    watcher.join();
    EXPECT_NE(received.find("event: status\ndata: {\"code\":\"CANCELLED\""), std::string::npos)
        << received.substr(received.size() > 300 ? received.size() - 300 : 0);
}

// From other machines only over TLS: with tls_cert/tls_key the page and the API are HTTPS (a
// certificate made here by the openssl tool), the login cookie is Secure, and plain HTTP on
// that port gets no answer.
TEST(WebGatewayTlsTest, HttpsWithTheDaemonsCertificateAndSecureCookies) {
    if (testing::runCommand("openssl version").exitCode != 0) {
        GTEST_SKIP() << "the openssl tool is not installed (scripts/setup.sh installs it)";
    }
    testing::ScratchDir dir("microvol-web-tls");
    const std::string d = dir.path().string();
    const auto made = testing::makeTestCertificates(d);
    ASSERT_EQ(made.exitCode, 0) << made.output;
    const int port = testing::freePort();
    std::ofstream(dir.path() / "tokens.yaml")
        << "tokens:\n"
        << testing::tokenEntry("bench", "operator", WebDaemon::kOperatorToken);
    std::ofstream(dir.path() / "microvold.yaml")
        << "web_listen: 127.0.0.1:" << port << "\ntls_cert: " << d << "/server.pem\ntls_key: " << d
        << "/server.key\ntoken_file: " << d << "/tokens.yaml\n";
    testing::Daemon daemon(dir.path() / "data", dir.path() / "microvold.yaml");
    ASSERT_TRUE(daemon.ready());

    httplib::SSLClient https("127.0.0.1", port);
    https.set_ca_cert_path((dir.path() / "ca.pem").c_str());
    https.enable_server_certificate_verification(true);
    auto page = https.Get("/");
    ASSERT_TRUE(page) << httplib::to_string(page.error());
    EXPECT_EQ(page->status, 200);
    auto login = https.Post("/api/login", json{{"token", WebDaemon::kOperatorToken}}.dump(), kJson);
    ASSERT_TRUE(login);
    ASSERT_EQ(login->status, 200);
    EXPECT_NE(login->get_header_value("Set-Cookie").find("; Secure"), std::string::npos)
        << login->get_header_value("Set-Cookie");
    auto info = https.Post("/api/v1/GetServerInfo",
                           {{"Authorization", std::string("Bearer ") + WebDaemon::kOperatorToken}},
                           "{}", kJson);
    ASSERT_TRUE(info);
    EXPECT_EQ(json::parse(info->body)["api_version"], "v1");

    httplib::Client plain("127.0.0.1", port);
    plain.set_read_timeout(5);
    auto refused = plain.Get("/");
    EXPECT_TRUE(!refused || refused->status != 200);  // a TLS port answers no plain request
}

// An ExportZarr store written through the gateway, then read back through /zarr/.
class WebZarrTest : public WebGatewayTest {
  protected:
    void SetUp() override {
        WebGatewayTest::SetUp();
        store_ = web_.dir().path() / "brain.ome.zarr";
        auto written = post("ExportZarr", {{"session_id", web_.session()}, {"path", store_}});
        ASSERT_TRUE(written);
        ASSERT_EQ(written->status, 200);
        ASSERT_NE(written->body.find("event: status\ndata: {\"code\":\"OK\""), std::string::npos)
            << written->body;
        url_ = "/zarr" + store_.string();
    }
    std::filesystem::path store_;
    std::string url_;
};

TEST_F(WebZarrTest, StoresAreServedReadOnlyWithCorsAndRanges) {
    auto c = client();
    auto attrs = c.Get((url_ + "/.zattrs").c_str(), bearer(WebDaemon::kViewerToken));
    ASSERT_TRUE(attrs);
    ASSERT_EQ(attrs->status, 200) << attrs->body;
    EXPECT_EQ(attrs->get_header_value("Content-Type"), "application/json");
    EXPECT_EQ(attrs->get_header_value("Access-Control-Allow-Origin"), "*");
    EXPECT_EQ(attrs->body, fileBytes(store_ / ".zattrs"));
    EXPECT_TRUE(json::parse(attrs->body).contains("multiscales"));

    // A chunk, by a range request: exactly those bytes of the file.
    std::filesystem::path chunk;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(store_ / "0")) {
        if (entry.is_regular_file() && entry.path().filename().string()[0] != '.' &&
            entry.file_size() > 16) {
            chunk = entry.path();
            break;
        }
    }
    ASSERT_FALSE(chunk.empty());
    auto headers = bearer(WebDaemon::kViewerToken);
    headers.emplace("Range", "bytes=4-13");
    auto part = c.Get(("/zarr" + chunk.string()).c_str(), headers);
    ASSERT_TRUE(part);
    EXPECT_EQ(part->status, 206);
    EXPECT_EQ(part->body, fileBytes(chunk).substr(4, 10));

    // A cross-origin viewer's preflight is answered without a token.
    auto preflight = c.Options((url_ + "/.zattrs").c_str(),
                               {{"Origin", "http://viewer.example"},
                                {"Access-Control-Request-Method", "GET"},
                                {"Access-Control-Request-Headers", "authorization"}});
    ASSERT_TRUE(preflight);
    EXPECT_EQ(preflight->status, 204);
    EXPECT_EQ(preflight->get_header_value("Access-Control-Allow-Origin"), "*");
    EXPECT_NE(preflight->get_header_value("Access-Control-Allow-Headers").find("Authorization"),
              std::string::npos);
}

TEST_F(WebZarrTest, OnlyStoreFilesAndOnlyWithAToken) {
    auto c = client();
    auto anonymous = c.Get((url_ + "/.zattrs").c_str());
    ASSERT_TRUE(anonymous);
    EXPECT_EQ(anonymous->status, 401);
    const auto viewer = bearer(WebDaemon::kViewerToken);
    const std::string root = web_.dir().path().string();
    // Beneath the export root but not in a store, out of the root, a `..` out of the store, the
    // store's directory itself, and a file that does not exist: one answer for all.
    for (const std::string& path :
         {"/zarr" + root + "/data/catalog.sqlite", std::string("/zarr/etc/passwd"),
          url_ + "/../data/catalog.sqlite", url_, url_ + "/0/nothing"}) {
        auto refused = c.Get(path.c_str(), viewer);
        ASSERT_TRUE(refused) << path;
        EXPECT_EQ(refused->status, 404) << path;
        EXPECT_EQ(refused->body.find("SQLite"), std::string::npos) << path;
    }
    auto write = c.Put((url_ + "/.zattrs").c_str(), viewer, "{}", kJson);
    ASSERT_TRUE(write);
    EXPECT_NE(write->status, 200);
    EXPECT_EQ(fileBytes(store_ / ".zattrs").find("multiscales") != std::string::npos, true);
}

TEST_F(WebZarrTest, PythonZarrReadsTheStoreOverHttpAsFromDisk) {
    if (testing::runCommand("/usr/bin/python3 -c 'import zarr, fsspec, aiohttp'").exitCode != 0) {
        GTEST_SKIP() << "python3-zarr, python3-fsspec or python3-aiohttp is not installed "
                        "(scripts/setup.sh installs them)";
    }
    const auto run = testing::runCommand("/usr/bin/python3 " MICROVOL_SOURCE_DIR
                                         "/tests/python/zarr_http_check.py http://127.0.0.1:" +
                                         std::to_string(web_.port()) + url_ + " " +
                                         WebDaemon::kViewerToken + " " + store_.string());
    EXPECT_EQ(run.exitCode, 0) << run.output;
    EXPECT_NE(run.output.find("ok: "), std::string::npos) << run.output;
}

}  // namespace
}  // namespace microvol
