#include "common/ids.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

using ::testing::HasSubstr;

TEST(IdsTest, PlantStyleIdsAreValid) {
  for (const char* id :
       {"B-0042", "ball-1", "J-0123456789ab", "size5", "youth.5_strict", "7", "A.b-C_d"}) {
    EXPECT_TRUE(IsValidId(id)) << id;
    EXPECT_TRUE(ValidateId("ball_id", id).ok()) << id;
  }
  EXPECT_TRUE(IsValidId(std::string(kMaxIdLength, 'a')));
}

TEST(IdsTest, PathLikeIdsAreRefused) {
  for (const char* id : {"", ".", "..", "../etc", "/etc/passwd", "a/b", "-rf", ".hidden", "_x",
                         "a b", "a\\b", "a:b", "a\nb", "ümlaut"}) {
    EXPECT_FALSE(IsValidId(id)) << id;
    const absl::Status s = ValidateId("ball_id", id);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << id;
    EXPECT_THAT(std::string(s.message()), HasSubstr("ball_id")) << id;
  }
  EXPECT_FALSE(IsValidId(std::string("a\0b", 3)));
  EXPECT_FALSE(IsValidId(std::string(kMaxIdLength + 1, 'a')));
}

TEST(IdsTest, ErrorsQuoteAtMost200CharactersOfTheInput) {
  const std::string huge = "x/" + std::string(10000, 'y');
  for (const absl::Status& s : {ValidateId("job_id", huge), ValidateId("job_id", "/" + huge),
                                ValidateRequestId("request_id", huge + "\x01")}) {
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_LT(s.message().size(), 300u) << s.message().size();
    EXPECT_EQ(std::string(s.message()).find(std::string(201, 'y')), std::string::npos);
  }
}

TEST(IdsTest, RequestIdsArePrintableAscii) {
  EXPECT_TRUE(ValidateRequestId("request_id", "mes-42/retry#1").ok());
  EXPECT_FALSE(ValidateRequestId("request_id", "").ok());
  EXPECT_FALSE(ValidateRequestId("request_id", "a b").ok());
  EXPECT_FALSE(ValidateRequestId("request_id", std::string(129, 'r')).ok());
}

}  // namespace
}  // namespace inkcell
