// Renders a tiny inline scene: a red box on a grey plane, seen straight down
// by a camera 1.0 m above the box top, with a green marker on the world +y
// side (which must appear in the upper half of the image: rows top-first).
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

#include "clap/render/renderer.h"

namespace clap::render {
namespace {

// Camera at z = 1.2 looking along -z (identity orientation): image right is
// world +x, image up is world +y. The box top is at z = 0.2, the plane at 0.
constexpr char kSceneXml[] = R"(
<mujoco>
  <statistic extent="2" center="0 0 0"/>
  <visual><global offwidth="64" offheight="64"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.5 0.5 0.5 1"/>
    <geom name="box" type="box" pos="0 0 0.1" size="0.1 0.1 0.1" rgba="1 0 0 1"/>
    <geom name="marker" type="box" pos="0 0.3 0.01" size="0.05 0.05 0.01" rgba="0 1 0 1"/>
    <site name="beacon" pos="0.3 0 0.05" size="0.05" rgba="0 0 1 1"/>
    <camera name="overhead" pos="0 0 1.2" fovy="45"/>
  </worldbody>
</mujoco>)";

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};

class RendererTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char error[512] = "";
    auto vfs = std::make_unique<mjVFS>();  // ~2 MB: not on the stack
    mj_defaultVFS(vfs.get());
    ASSERT_EQ(mj_makeEmptyFileVFS(vfs.get(), "scene.xml", sizeof(kSceneXml) - 1), 0);
    std::memcpy(vfs->filedata[0], kSceneXml, sizeof(kSceneXml) - 1);
    model_.reset(mj_loadXML("scene.xml", vfs.get(), error, sizeof error));
    mj_deleteVFS(vfs.get());
    ASSERT_TRUE(model_) << error;
    data_.reset(mj_makeData(model_.get()));
    mj_forward(model_.get(), data_.get());
  }

  std::unique_ptr<mjModel, ModelDeleter> model_;
  std::unique_ptr<mjData, DataDeleter> data_;
};

struct Rgb {
  int r, g, b;
};
Rgb pixel(const robot::Image& im, int x, int y) {
  const std::size_t i = (static_cast<std::size_t>(y) * im.width + x) * 3;
  return {im.rgb[i], im.rgb[i + 1], im.rgb[i + 2]};
}

class RendererSizeTest : public RendererTest, public ::testing::WithParamInterface<int> {};

TEST_P(RendererSizeTest, RedBoxAtCentreFloorInCorner) {
  const int side = GetParam();
  Renderer renderer(model_.get(), {.width = side, .height = side});
  robot::Image im = renderer.rgb(data_.get(), "overhead");
  ASSERT_EQ(im.width, side);
  ASSERT_EQ(im.height, side);
  ASSERT_EQ(im.rgb.size(), static_cast<std::size_t>(side) * side * 3);

  const Rgb centre = pixel(im, side / 2, side / 2);
  EXPECT_GT(centre.r, 100);
  EXPECT_GT(centre.r, 2 * centre.g + 10);
  EXPECT_GT(centre.r, 2 * centre.b + 10);

  const Rgb corner = pixel(im, 1, 1);
  EXPECT_LT(corner.r, 2 * corner.g + 10) << "corner should see the grey floor";
  EXPECT_GT(corner.r + corner.g + corner.b, 30) << "the floor is lit";
}

INSTANTIATE_TEST_SUITE_P(Sizes, RendererSizeTest, ::testing::Values(96, 224));

TEST_F(RendererTest, RowsAreTopFirst) {
  Renderer renderer(model_.get(), {.width = 96, .height = 96});
  robot::Image im = renderer.rgb(data_.get(), "overhead");
  // The marker is at world y = +0.3: image row 48 - 0.3 / (1.19 tan 22.5°) * 48 ≈ 19.
  int green_top = 0, green_bottom = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) {
      const Rgb p = pixel(im, x, y);
      if (p.g > 100 && p.g > 2 * p.r + 10 && p.g > 2 * p.b + 10) (y < 48 ? green_top : green_bottom)++;
    }
  }
  EXPECT_GT(green_top, 10);
  EXPECT_EQ(green_bottom, 0);
  // Its centre row: about 19.
  for (int y : {17, 19, 21}) {
    const Rgb p = pixel(im, 48, y);
    EXPECT_GT(p.g, 2 * p.r) << "row " << y;
  }
}

TEST_F(RendererTest, DepthIsMetricAlongTheCameraAxis) {
  Renderer renderer(model_.get(), {.width = 96, .height = 96});
  DepthImage depth;
  robot::Image im = renderer.rgbd(data_.get(), "overhead", &depth);
  ASSERT_EQ(depth.width, 96);
  ASSERT_EQ(depth.height, 96);
  ASSERT_EQ(depth.metres.size(), 96u * 96u);
  // Camera at 1.2 m, box top at 0.2 m: 1.0 m at the centre.
  EXPECT_NEAR(depth.metres[48 * 96 + 48], 1.0, 0.003);
  // The floor (z = 0) in a corner is 1.2 m away along the axis (not along the ray).
  EXPECT_NEAR(depth.metres[1 * 96 + 1], 1.2, 0.003);
  EXPECT_FALSE(im.empty());
}

TEST_F(RendererTest, SameStateRendersIdentically) {
  Renderer renderer(model_.get(), {.width = 96, .height = 96});
  const robot::Image a = renderer.rgb(data_.get(), "overhead");
  const robot::Image b = renderer.rgb(data_.get(), "overhead");
  EXPECT_EQ(a.rgb, b.rgb);
}

TEST_F(RendererTest, SeesModelChangesBetweenCalls) {
  Renderer renderer(model_.get(), {.width = 96, .height = 96});
  const int box = mj_name2id(model_.get(), mjOBJ_GEOM, "box");
  model_->geom_rgba[4 * box + 0] = 0.0f;
  model_->geom_rgba[4 * box + 2] = 1.0f;  // now blue
  const robot::Image im = renderer.rgb(data_.get(), "overhead");
  const Rgb centre = pixel(im, 48, 48);
  EXPECT_GT(centre.b, 2 * centre.r + 10);
}

TEST_F(RendererTest, TwoRenderersInOneThreadKeepTheirOwnSizes) {
  Renderer small(model_.get(), {.width = 32, .height = 24});
  Renderer large(model_.get(), {.width = 128, .height = 128});
  const robot::Image a = small.rgb(data_.get(), "overhead");
  const robot::Image b = large.rgb(data_.get(), "overhead");
  const robot::Image c = small.rgb(data_.get(), "overhead");
  EXPECT_EQ(a.width, 32);
  EXPECT_EQ(a.height, 24);
  EXPECT_EQ(b.width, 128);
  EXPECT_EQ(a.rgb, c.rgb);
}

int count_blue(const robot::Image& im) {
  int n = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) {
      const Rgb p = pixel(im, x, y);
      n += p.b > 100 && p.b > 2 * p.r + 10 && p.b > 2 * p.g + 10;
    }
  }
  return n;
}

TEST_F(RendererTest, SitesAreHiddenUnlessAsked) {
  Renderer plain(model_.get(), {.width = 96, .height = 96});
  Renderer with_sites(model_.get(), {.width = 96, .height = 96, .show_sites = true});
  EXPECT_EQ(count_blue(plain.rgb(data_.get(), "overhead")), 0);
  EXPECT_GT(count_blue(with_sites.rgb(data_.get(), "overhead")), 20);
}

TEST_F(RendererTest, ShadowsAndMultisamplingStillSeeTheBox) {
  Renderer renderer(model_.get(), {.width = 96, .height = 96, .shadows = true, .multisample = true});
  DepthImage depth;
  const robot::Image im = renderer.rgbd(data_.get(), "overhead", &depth);
  const Rgb centre = pixel(im, 48, 48);
  EXPECT_GT(centre.r, 2 * centre.g + 10);
  EXPECT_NEAR(depth.metres[48 * 96 + 48], 1.0, 0.003);
}

// A window rendered small is the crop of the full image rendered large:
// the window x in [0, 0.5], y in [-0.75, -0.25] of a 128 px image is its
// columns 64..95 and rows 16..47, which a 32 px window render must show.
TEST_F(RendererTest, AWindowIsTheCropOfALargerRender) {
  Renderer large(model_.get(), {.width = 128, .height = 128});
  Renderer small(model_.get(), {.width = 32, .height = 32});
  const robot::Image full = large.rgb(data_.get(), "overhead");
  const robot::Image window = small.rgb_window(data_.get(), "overhead", {{0.25, -0.5}, 0.25});
  ASSERT_EQ(window.width, 32);
  ASSERT_EQ(window.height, 32);
  double difference = 0;
  int coloured = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const Rgb a = pixel(window, x, y), b = pixel(full, 64 + x, 16 + y);
      difference += std::abs(a.r - b.r) + std::abs(a.g - b.g) + std::abs(a.b - b.b);
      coloured += b.g > 2 * b.r + 10;  // the green marker's corner is in this crop
    }
  EXPECT_GT(coloured, 20);
  EXPECT_LT(difference / (32 * 32 * 3), 2.0);
  // The whole image as a window is the image.
  const robot::Image whole = small.rgb_window(data_.get(), "overhead", {{0.0, 0.0}, 1.0});
  EXPECT_EQ(whole.rgb, small.rgb(data_.get(), "overhead").rgb);
}

// Centred on the marker (world (0, 0.3), 1.18 m below the camera:
// v = -0.3 / (1.18 tan 22.5 deg) = -0.614), a quarter-size window shows it
// at its centre and four times as large as the full image does.
TEST_F(RendererTest, AWindowMagnifiesWhatItIsCentredOn) {
  Renderer r(model_.get(), {.width = 64, .height = 64});
  const auto green = [](const robot::Image& im) {
    int n = 0;
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) {
        const Rgb p = pixel(im, x, y);
        n += p.g > 100 && p.g > 2 * p.r + 10;
      }
    return n;
  };
  const robot::Image full = r.rgb(data_.get(), "overhead");
  const robot::Image window = r.rgb_window(data_.get(), "overhead", {{0.0, -0.614}, 0.25});
  const Rgb centre = pixel(window, 32, 32);
  EXPECT_GT(centre.g, 2 * centre.r + 10);
  const double ratio = static_cast<double>(green(window)) / green(full);
  EXPECT_NEAR(ratio, 16.0, 3.0);  // area: four times the side
  EXPECT_THROW(r.rgb_window(data_.get(), "overhead", {{0.0, 0.0}, 0.0}), std::invalid_argument);
  EXPECT_THROW(r.rgb_window(data_.get(), "overhead", {{NAN, 0.0}, 0.5}), std::invalid_argument);
}

TEST_F(RendererTest, UnknownCameraNamesTheCamerasThereAre) {
  Renderer renderer(model_.get(), {.width = 16, .height = 16});
  try {
    renderer.rgb(data_.get(), "wrist");
    FAIL() << "expected an exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("wrist"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("overhead"), std::string::npos);
  }
}

TEST_F(RendererTest, RejectsBadSizes) {
  EXPECT_THROW(Renderer(model_.get(), {.width = 0, .height = 96}), std::invalid_argument);
  EXPECT_THROW(Renderer(nullptr, {}), std::invalid_argument);
}

TEST_F(RendererTest, GlInfoNamesTheBackend) {
  Renderer renderer(model_.get(), {.width = 16, .height = 16});
  const GlInfo info = renderer.gl_info();
  EXPECT_TRUE(info.backend == "egl" || info.backend == "osmesa");
  EXPECT_EQ(info.backend, renderer.backend());
  if (const char* forced = std::getenv("CLAP_GL")) {
    EXPECT_EQ(info.backend, forced);
  }
  if (const char* platform = std::getenv("CLAP_EGL_PLATFORM"); platform && info.backend == "egl") {
    EXPECT_EQ(info.platform.rfind(platform, 0), 0u) << info.platform;
  }
  EXPECT_NE(info.version, "?");
  EXPECT_NE(info.renderer, "?");
}

}  // namespace
}  // namespace clap::render
